//! Raw bytes into a link's frame reader and handlers.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    t3_daemon::fuzzing::Harness::new().feed_raw(data);
});
