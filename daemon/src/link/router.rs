//! Routing, as MAVLink's routing rules have it: routes learned from what each `(system,
//! component)` sent and where from — the other components of our own system too — a targeted
//! message forwarded to its route, a broadcast to every other peer, never back to the sender,
//! never our own messages looped back.

use super::*;

/// Routing, as mavlink-router does: learns where each system and component is heard, and
/// forwards what is not only for us — broadcasts to every other peer of every link, targeted
/// messages to where their target was heard — never back to the peer it came from.
pub(in crate::link) async fn route(
    link: &Link,
    shared: &Shared,
    header: &MavHeader,
    target: (Option<u8>, Option<u8>),
    bytes: &[u8],
    from: SocketAddr,
) {
    let source = (header.system_id as u8, header.component_id);
    if source == (shared.system_id, COMPONENT_ID) || source.0 == 0 {
        // Our own messages coming back (a loop), or nobody's. The other components of our
        // system (a camera, a companion computer's processes) are routed like anyone else.
        return;
    }
    let here: Route = (link.index, from);
    let destinations: Vec<Route> = {
        let mut routes = shared.routes.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(r) = routes.iter_mut().find(|r| r.0 == source) {
            r.1 = here;
        } else if routes.len() < 64 {
            routes.push((source, here));
        }
        match target {
            (None, _) | (Some(0), _) => {
                let Some(links) = shared.links.get() else {
                    return;
                };
                links
                    .iter()
                    .flat_map(|l| l.peers.all().into_iter().map(|p| (l.index, p)))
                    .filter(|r| *r != here)
                    .collect()
            }
            (Some(s), c) if s == shared.system_id => match c {
                Some(c) if c != 0 && c != COMPONENT_ID => routes
                    .iter()
                    .filter(|r| r.0 == (s, c) && r.1 != here)
                    .map(|r| r.1)
                    .collect(),
                _ => Vec::new(),
            },
            (Some(s), c) => {
                let mut d: Vec<Route> = routes
                    .iter()
                    .filter(|r| r.0.0 == s && c.is_none_or(|c| c == 0 || c == r.0.1) && r.1 != here)
                    .map(|r| r.1)
                    .collect();
                d.dedup();
                d
            }
        }
    };
    if destinations.is_empty() {
        return;
    }
    let Some(links) = shared.links.get() else {
        return;
    };
    // The frame as it came (header, sequence and any signature kept).
    for (index, addr) in destinations {
        if let Some(l) = links.iter().find(|l| l.index == index) {
            l.send_bytes(bytes.to_vec(), addr).await;
        }
    }
}
