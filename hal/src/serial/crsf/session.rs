//! The CRSF session: channels and link quality to the sticks.

use crate::serial::driver::prelude::*;

pub(crate) async fn crsf_session(
    mut port: SerialStream,
    out: &Latest<RcInput>,
    health: &Health,
    clock: Clock,
) -> Result<(), DeviceError> {
    health.set_ready(); // a receiver only talks while the transmitter is on
    let mut decoder = crsf::Decoder::default();
    let mut buf = BytesMut::with_capacity(512);
    let mut lq = 0u8;
    let mut lq_seen = false;
    receive(&mut port, &mut buf, &mut decoder, health, SILENT_OK, |f| {
        match f {
            crsf::Frame::Link(l) => {
                lq = l.uplink_link_quality;
                lq_seen = true;
            }
            crsf::Frame::Channels(ch) => {
                health.frame();
                put(
                    out,
                    RcInput {
                        t: clock.now(),
                        channels: ch,
                        count: 16,
                        link_quality: lq,
                        // ExpressLRS reports a link quality of 0 while the link is lost.
                        failsafe: lq_seen && lq == 0,
                    },
                );
            }
            crsf::Frame::Other(_) => {}
        }
        Flow::Go
    })
    .await
}
