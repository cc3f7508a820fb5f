//! The SBUS session: every frame to the sticks.

use crate::serial::driver::prelude::*;

pub(crate) async fn sbus_session(
    mut port: SerialStream,
    out: &Latest<RcInput>,
    health: &Health,
    clock: Clock,
) -> Result<(), DeviceError> {
    health.set_ready();
    let mut decoder = sbus::Decoder::default();
    let mut buf = BytesMut::with_capacity(256);
    receive(&mut port, &mut buf, &mut decoder, health, SILENT_OK, |f| {
        health.frame();
        put(
            out,
            RcInput {
                t: clock.now(),
                channels: f.channels,
                count: 16,
                link_quality: if f.frame_lost { 0 } else { 100 },
                failsafe: f.failsafe,
            },
        );
        Flow::Go
    })
    .await
}
