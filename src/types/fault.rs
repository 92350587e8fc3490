//! Device fault kinds, made and handled on the real-time thread.
//!
//! A fault is `Copy`, with only `&'static str` reasons, so building, matching and dropping
//! one on the real-time thread touches no heap. The device's name is attached off that
//! thread, when the fault is reported ([`DeviceFault::describe`]).

/// Why a device could not be read or written. The message says what to do about it; the
/// device's name comes from [`DeviceFault::describe`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum DeviceFault {
    #[error("disconnected ({why}); reconnect it and restart the loop")]
    Disconnected { why: &'static str },
    #[error("reported a non-finite position; check the device's calibration")]
    NonFinite,
    #[error("{why}")]
    Other { why: &'static str },
}

impl DeviceFault {
    /// The fault as a one-line error naming `device` (allocates: call it off the real-time
    /// thread, e.g. where the loop's counters or a status line are read).
    pub fn describe(self, device: &str) -> DeviceFaultError {
        DeviceFaultError {
            device: device.to_string(),
            fault: self,
        }
    }
}

/// A [`DeviceFault`] with the name of the device it happened on.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{device}: {fault}")]
pub struct DeviceFaultError {
    pub device: String,
    pub fault: DeviceFault,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn described_faults_name_the_device_and_the_fix() {
        assert_eq!(
            DeviceFault::NonFinite.describe("phantom-1").to_string(),
            "phantom-1: reported a non-finite position; check the device's calibration"
        );
        let unplugged = DeviceFault::Disconnected {
            why: "USB link lost",
        };
        assert_eq!(
            unplugged.describe("gimbal").to_string(),
            "gimbal: disconnected (USB link lost); reconnect it and restart the loop"
        );
    }
}
