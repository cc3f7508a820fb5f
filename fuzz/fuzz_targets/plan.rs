//! QGroundControl .plan JSON and QGC WPL 110 text: read, written, read again.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    t3_daemon::fuzzing::plan(data);
});
