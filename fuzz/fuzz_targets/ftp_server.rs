//! MAVLink FTP requests into the server: no panic, nothing reached outside its mounts.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    t3_daemon::fuzzing::ftp(data);
});
