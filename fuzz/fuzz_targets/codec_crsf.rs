//! The crsf serial decoder, fed in chunks of any size.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    t3_hal::serial::fuzzing::decode(t3_hal::serial::fuzzing::Codec::Crsf, data);
});
