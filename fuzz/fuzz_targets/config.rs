//! The daemon's TOML configuration over the embedded default.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    t3_daemon::fuzzing::config(data);
});
