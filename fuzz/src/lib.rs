//! Checks shared by the fuzz targets: each target first calls its dialect's `fuzz_parse` (no
//! panic, no hang, rewrite without edits is byte-identical), then [`check_feed_edit`].

use robomach_postproc::nc::{Feed, FeedEdit, NcDialect, NcOptions, ProgramEdits, SourceFile};

/// The feed the check writes [m/s]: 10 mm/s = 600 mm/min = 60 cm/min, round in every unit.
const NEW_FEED: f64 = 0.01;

/// Parse `files`; if they parse and have a motion with a TCP feed, set that motion's feed (which
/// one depends on `pick`) to [`NEW_FEED`]. A writer may refuse the edit (an error); if it
/// accepts, the rewritten files must parse again to the same motions, frames and feeds except
/// the edited feed, which must be the new one to the precision of the written value (5 %: a
/// feed written in whole inch/min or whole mm/s).
pub fn check_feed_edit(dialect: &dyn NcDialect, files: Vec<SourceFile>, options: &NcOptions, pick: usize) {
    let Ok(program) = dialect.parse(files, options) else { return };
    let tcp: Vec<usize> =
        program.motions.iter().enumerate().filter(|(_, m)| matches!(m.feed, Feed::Tcp(_))).map(|(i, _)| i).collect();
    if tcp.is_empty() {
        return;
    }
    let edited = tcp[pick % tcp.len()];
    let mut edits = ProgramEdits::default();
    edits.feeds.insert(edited, FeedEdit::Set(NEW_FEED));
    let Ok(out) = dialect.rewrite(&program, &edits, options) else { return };
    let again = match dialect.parse(out.clone(), options) {
        Ok(p) => p,
        Err(e) => panic!("the program with motion {edited}'s feed set no longer parses:\n{e}\n--- rewritten:\n{}", show(&out)),
    };
    assert_eq!(again.motions.len(), program.motions.len(), "a feed edit changed the number of motions");
    assert_eq!(format!("{:?}", again.frames), format!("{:?}", program.frames), "a feed edit changed the frames");
    for (j, (a, b)) in program.motions.iter().zip(&again.motions).enumerate() {
        // Debug text compares NaN equal to NaN (the checks are on what the text says).
        assert_eq!(format!("{:?}", a.target), format!("{:?}", b.target), "a feed edit changed motion {j}'s target");
        assert_eq!(
            format!("{:?}", a.interpolation),
            format!("{:?}", b.interpolation),
            "a feed edit changed motion {j}'s interpolation"
        );
        assert_eq!(a.frame, b.frame, "a feed edit changed motion {j}'s frame");
        assert_eq!(a.tool, b.tool, "a feed edit changed motion {j}'s tool");
        if j == edited {
            match b.feed {
                Feed::Tcp(f) if (f - NEW_FEED).abs() <= 0.05 * NEW_FEED => {}
                other => panic!("motion {j}: feed set to {NEW_FEED} m/s reads back as {other:?}\n--- rewritten:\n{}", show(&out)),
            }
        } else {
            assert_eq!(
                format!("{:?}", a.feed),
                format!("{:?}", b.feed),
                "setting motion {edited}'s feed changed motion {j}'s\n--- rewritten:\n{}",
                show(&out)
            );
        }
    }
}

fn show(files: &[SourceFile]) -> String {
    files.iter().map(|f| format!("=== {}\n{}", f.name, f.text)).collect::<Vec<_>>().join("\n")
}

/// A pick from the input bytes (so the fuzzer can steer which motion is edited).
pub fn pick(data: &[u8]) -> usize {
    data.iter().fold(0usize, |h, &b| h.wrapping_mul(31).wrapping_add(b as usize))
}

/// One source file named `name` holding `data` (lossy UTF-8, as the dialects' `fuzz_parse`).
pub fn one_file(name: &str, data: &[u8]) -> Vec<SourceFile> {
    vec![SourceFile { name: name.into(), path: None, text: String::from_utf8_lossy(data).into_owned() }]
}
