#![no_main]
//! Fuzz the KRL reader and writer (a NUL byte separates the .src from the .dat): no panic or
//! hang, rewrite without edits is the input, a feed edit re-parses to the edited feed and nothing
//! else changed.

use libfuzzer_sys::fuzz_target;
use robomach_fuzz::{check_feed_edit, pick};
use robomach_postproc::nc::krl::{self, Krl};
use robomach_postproc::nc::{NcOptions, SourceFile};

fuzz_target!(|data: &[u8]| {
    krl::fuzz_parse(data);
    let text = String::from_utf8_lossy(data);
    let files = match text.split_once('\0') {
        Some((src, dat)) => vec![
            SourceFile { name: "fuzz.src".into(), path: None, text: src.to_owned() },
            SourceFile { name: "fuzz.dat".into(), path: None, text: dat.to_owned() },
        ],
        None => vec![SourceFile { name: "fuzz.src".into(), path: None, text: text.into_owned() }],
    };
    check_feed_edit(&Krl, files, &NcOptions::default(), pick(data));
});
