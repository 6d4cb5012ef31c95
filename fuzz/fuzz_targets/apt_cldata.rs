#![no_main]
//! Fuzz the AptCldata reader and writer: no panic or hang, rewrite without edits is the input, a feed
//! edit re-parses to the edited feed and nothing else changed.

use libfuzzer_sys::fuzz_target;
use robomach_fuzz::{check_feed_edit, one_file, pick};
use robomach_postproc::nc::NcOptions;
use robomach_postproc::nc::apt_cldata::{self, AptCldata};

fuzz_target!(|data: &[u8]| {
    apt_cldata::fuzz_parse(data);
    let options = NcOptions::default();
    check_feed_edit(&AptCldata, one_file("fuzz.cl", data), &options, pick(data));
});
