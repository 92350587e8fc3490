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
    /// A haptic arm's driver reported an error ([`ArmFault`]).
    #[error("{0}")]
    Arm(ArmFault),
    /// The arm's servo loop (the vendor's scheduler thread) delivered no reading within the
    /// bounded wait: the driver thread died or stalled.
    #[error(
        "the servo loop stopped (no reading within {ms} ms); check the driver and the cable, then restart"
    )]
    ServoStopped { ms: u32 },
    /// A reading that cannot be a fingertip (NaN, or a jump no hand makes in one servo
    /// tick) was held back from the grasper with the force at zero.
    #[error("reading quarantined ({why}); force held at zero until the readings are sane")]
    Quarantined { why: &'static str },
    #[error("{why}")]
    Other { why: &'static str },
}

/// Errors a haptic arm's vendor library reports (OpenHaptics' error codes, Force Dimension's
/// error numbers), each with what the user can do about it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum ArmFault {
    #[error(
        "communication error ({code}); check the cable and the driver ({}), then restart",
        diagnostic_tool(code)
    )]
    CommError { code: &'static str },
    #[error(
        "exceeded its maximum force; forces ramp back in — lower the scene's stiffness if it repeats"
    )]
    ExceededMaxForce,
    #[error(
        "exceeded its force impulse limit (a kick); forces ramp back in — hold the thimble steadier"
    )]
    ExceededImpulse,
    #[error("exceeded its maximum velocity; forces ramp back in — move more slowly")]
    ExceededVelocity,
    #[error("motors are warm; forces stay off while they cool — let the arm rest a minute")]
    WarmMotors,
    #[error(
        "needs calibration; put the stylus in the inkwell or run Touch_Diagnostic's calibration"
    )]
    CalibrationNeeded,
    #[error(
        "the OpenHaptics licence is invalid; install a valid licence (or the academic edition)"
    )]
    License,
    #[error(
        "not found; check the device name in Touch_Setup (or devices.toml) and that it is plugged in"
    )]
    NotFound,
    #[error(
        "is already initialised by another program; close it (another graspxr, Touch_Diagnostic)"
    )]
    AlreadyInitialised,
    #[error("the scheduler failed ({code}); restart graspxr")]
    Scheduler { code: &'static str },
    #[error("reported a device error ({code}); check the device and restart")]
    Device { code: &'static str },
}

/// The vendor's own diagnostic program for an error code: the one a user of that arm has
/// installed (OpenHaptics' codes start `HD_`, Force Dimension's `DHD_`).
fn diagnostic_tool(code: &str) -> &'static str {
    if code.starts_with("DHD") {
        "Force Dimension's HapticDesk"
    } else {
        "Touch_Diagnostic"
    }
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
        let comm = DeviceFault::Arm(ArmFault::CommError {
            code: "HD_COMM_ERROR",
        });
        assert_eq!(
            comm.describe("PHANToM 2").to_string(),
            "PHANToM 2: communication error (HD_COMM_ERROR); check the cable and the driver (Touch_Diagnostic), then restart"
        );
        let dhd = DeviceFault::Arm(ArmFault::CommError {
            code: "DHD_ERROR_COM",
        });
        assert_eq!(
            dhd.describe("omega.3").to_string(),
            "omega.3: communication error (DHD_ERROR_COM); check the cable and the driver (Force Dimension's HapticDesk), then restart"
        );
        let stall = DeviceFault::ServoStopped { ms: 4 }.describe("PHANToM 1");
        assert!(
            stall
                .to_string()
                .starts_with("PHANToM 1: the servo loop stopped")
        );
        for f in [
            ArmFault::ExceededMaxForce,
            ArmFault::ExceededImpulse,
            ArmFault::ExceededVelocity,
            ArmFault::WarmMotors,
            ArmFault::CalibrationNeeded,
            ArmFault::License,
            ArmFault::NotFound,
            ArmFault::AlreadyInitialised,
        ] {
            let line = DeviceFault::Arm(f).describe("arm").to_string();
            assert!(!line.contains('\n') && line.contains("; "), "{line}");
        }
    }
}
