//! The parameter protocol's messages.

use super::*;

pub(super) fn param_value(store: &ParamStore, index: usize) -> Option<MavMessage> {
    let (name, value) = store.get(index)?;
    Some(MavMessage::PARAM_VALUE(mav::PARAM_VALUE_DATA {
        param_value: value.encode(),
        param_count: store.len() as u16,
        param_index: index as u16,
        param_id: name.into(),
        param_type: match value {
            ParamValue::Int(_) => mav::MavParamType::MAV_PARAM_TYPE_INT32,
            ParamValue::Real(_) => mav::MavParamType::MAV_PARAM_TYPE_REAL32,
        },
    }))
}

pub(super) fn param_error(
    to: &MavHeader,
    name: &str,
    index: i16,
    error: mav::MavParamError,
) -> MavMessage {
    MavMessage::PARAM_ERROR(mav::PARAM_ERROR_DATA {
        param_index: index,
        target_system: to.system_id as u8,
        target_component: to.component_id,
        param_id: name.into(),
        error,
    })
}

/// PARAM_REQUEST_LIST, PARAM_REQUEST_READ, PARAM_SET.
pub(super) async fn handle_param(
    link: &Link,
    shared: &Shared,
    header: &MavHeader,
    msg: MavMessage,
    from: SocketAddr,
) {
    let header = *header;
    match msg {
        MavMessage::PARAM_REQUEST_LIST(r)
            if shared.targets_us(r.target_system, r.target_component) =>
        {
            let all: Vec<MavMessage> = {
                let store = shared.params.lock().unwrap_or_else(|e| e.into_inner());
                (0..store.len())
                    .filter_map(|i| param_value(&store, i))
                    .collect()
            };
            for m in all {
                link.send_to(&m, from).await;
            }
        }
        MavMessage::PARAM_REQUEST_READ(r)
            if shared.targets_us(r.target_system, r.target_component) =>
        {
            let name = r
                .param_id
                .to_str()
                .unwrap_or("")
                .trim_end_matches('\0')
                .to_owned();
            let reply = {
                let store = shared.params.lock().unwrap_or_else(|e| e.into_inner());
                let index = if r.param_index >= 0 {
                    Some(r.param_index as usize)
                } else {
                    store.index_of(&name)
                };
                index.and_then(|i| param_value(&store, i))
            };
            match reply {
                Some(m) => link.send_to(&m, from).await,
                None => {
                    link.send_to(
                        &param_error(
                            &header,
                            &name,
                            r.param_index,
                            mav::MavParamError::MAV_PARAM_ERROR_DOES_NOT_EXIST,
                        ),
                        from,
                    )
                    .await
                }
            }
        }
        MavMessage::PARAM_SET(r) if shared.targets_us(r.target_system, r.target_component) => {
            let name = r
                .param_id
                .to_str()
                .unwrap_or("")
                .trim_end_matches('\0')
                .to_owned();
            // Our parameters are INT32 or REAL32; any other type (REAL64, UINT8, …) is a
            // mismatch, whatever the parameter (as PX4 answers it).
            let set = match r.param_type {
                mav::MavParamType::MAV_PARAM_TYPE_INT32 => Some(true),
                mav::MavParamType::MAV_PARAM_TYPE_REAL32 => Some(false),
                _ => None,
            }
            .ok_or(ParamRefusal::TypeMismatch)
            .and_then(|is_int| {
                shared.params.lock().unwrap_or_else(|e| e.into_inner()).set(
                    &name,
                    r.param_value,
                    is_int,
                )
            });
            match set {
                Ok((index, value)) => {
                    shared.param_set(index, value).await;
                    let m = param_value(
                        &shared.params.lock().unwrap_or_else(|e| e.into_inner()),
                        index,
                    );
                    if let Some(m) = m {
                        link.broadcast(&m).await;
                    }
                }
                Err(why) => {
                    let error = match why {
                        ParamRefusal::DoesNotExist => {
                            mav::MavParamError::MAV_PARAM_ERROR_DOES_NOT_EXIST
                        }
                        ParamRefusal::OutOfRange => {
                            mav::MavParamError::MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE
                        }
                        ParamRefusal::TypeMismatch => {
                            mav::MavParamError::MAV_PARAM_ERROR_TYPE_MISMATCH
                        }
                    };
                    link.send_to(&param_error(&header, &name, -1, error), from)
                        .await;
                    // And the value that stands, as PX4 answers a refused set.
                    let m = {
                        let store = shared.params.lock().unwrap_or_else(|e| e.into_inner());
                        store.index_of(&name).and_then(|i| param_value(&store, i))
                    };
                    if let Some(m) = m {
                        link.send_to(&m, from).await;
                    }
                }
            }
        }
        _ => {}
    }
}
