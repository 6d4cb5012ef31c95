#![no_main]
//! Fuzz the Inform reader and writer: no panic or hang, rewrite without edits is the input, a feed
//! edit re-parses to the edited feed and nothing else changed.

use libfuzzer_sys::fuzz_target;
use robomach_fuzz::{check_feed_edit, one_file, pick};
use robomach_postproc::nc::NcOptions;
use robomach_postproc::nc::inform::{self, Inform};

fuzz_target!(|data: &[u8]| {
    inform::fuzz_parse(data);
    let options = NcOptions { inform_pulses_per_degree: Some([100.0, -120.0, 130.0, 90.0, 95.0, 60.0]), ..NcOptions::default() };
    check_feed_edit(&Inform, one_file("fuzz.JBI", data), &options, pick(data));
});
