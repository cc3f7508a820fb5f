//! MAVLink frames built with the right CRC_EXTRA (and raw runs) into a link: every handler.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    t3_daemon::fuzzing::Harness::new().feed_script(data);
});
