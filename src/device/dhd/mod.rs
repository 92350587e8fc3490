//! Force Dimension arms (omega, sigma, delta, lambda; the Novint Falcon through the same SDK)
//! through libdhd ([`ffi`], opened at run time).
//!
//! DHD has no scheduler of its own: graspxr's real-time thread calls it directly, timer-paced,
//! once per tick (read position, gripper and orientation; set the force). One arm drives both
//! fingertips: with a gripper (sigma.7, omega.7) the gripper opening *is* the aperture r, the
//! thumb and index sitting at centre ∓ gap/2 along the wrist's Y axis (the gripper's
//! opening direction, thumb on −Y as `dhdGetGripperThumbPos` has it; the rotation is the
//! orientation frame where the device has a wrist, identity otherwise); without one the
//! aperture is fixed ([`DhdOptions::aperture_m`]).
//!
//! Frames: Force Dimension's device frame is +X toward the user, +Y right, +Z up; graspxr's
//! (the Phantom's, the world's) +X right, +Y up, +Z toward the user. The arm reports in
//! graspxr's axes — (x, y, z) = (y, z, x) of DHD's, a rotation, no scale — so one colocation
//! calibration convention serves every arm; forces go back the same way.
//! The same safety chain as the Phantom's ([`super::arm`]): ramp, quarantine, continuous
//! cap, clutch (button [`DhdOptions::clutch_button`]), faults to the UI.
//!
//! The velocity guard: when the end effector moves too fast the device turns its own forces
//! off (`dhdGetStatus`: FORCE off, FORCEOFFCAUSE = `DHD_FORCEOFF_VELOCITY`) and they stay off
//! until the application calls `dhdEnableForce(DHD_ON)` again. The arm polls the status every
//! tick; on a trip it reports "exceeded its maximum velocity" (one line, the UI's status),
//! commands zero, waits until the arm has been slower than [`GUARD_SLOW_M_S`] for
//! [`GUARD_SLOW_FOR_S`] (re-enabling while it still moves would trip it again, and push the
//! hand with full force mid-motion), re-enables forces and ramps them in over 1 s.
//!
//! An unplugged arm (communication errors on every call for [`super::lost_arm::LOST_AFTER_S`]
//! of loop time) is lost for the session, as a Phantom is ([`LostArm`]): the force stays at
//! zero and the hand opens from the last good reading, so whatever it held falls to rest.

pub mod ffi;

use std::sync::Arc;

use glam::{DMat3, DVec3};

use self::ffi::{DhdLib, DhdLoadError};
use super::arm::{Clutch, ClutchKey, FaultBoard, FaultWatch, ForceRamp, Quarantine, cap_force};
use super::listing::DeviceEntry;
use super::lost_arm::LostArm;
use super::pointing::PointingSource;
use super::{DeviceFault, HapticDevice};
use crate::types::FingertipInput;
use crate::types::fault::ArmFault;

/// After a velocity-guard trip the arm counts as slow again below this speed, m/s (a hand
/// holding the handle still drifts ~1 cm/s; the guards trip at tenths of a m/s).
pub const GUARD_SLOW_M_S: f64 = 0.05;
/// … and must stay slow this long before forces are re-enabled, s.
pub const GUARD_SLOW_FOR_S: f64 = 0.2;

#[derive(Clone, Debug, PartialEq)]
pub struct DhdOptions {
    /// Which device (`dhdOpenID`), 0 = the first.
    pub index: i8,
    /// Thumb–index distance when the device has no gripper, m.
    pub aperture_m: f64,
    /// The force cap, N (DHD reports no nominal force: omega.x 12 N, sigma.7 20 N, Falcon
    /// ~9 N; the default stays below all of them).
    pub max_force_n: f64,
    /// Button index (`dhdGetButton`) that holds the clutch.
    pub clutch_button: i32,
    pub base_m: DVec3,
}

impl Default for DhdOptions {
    fn default() -> Self {
        Self {
            index: 0,
            aperture_m: 0.08,
            max_force_n: 8.0,
            clutch_button: 1,
            base_m: DVec3::ZERO,
        }
    }
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DhdOpenError {
    #[error(transparent)]
    Library(#[from] DhdLoadError),
    #[error("Force Dimension device {index}: {fault} ({why})")]
    Open {
        index: i8,
        fault: ArmFault,
        why: String,
    },
}

/// DHD axes → graspxr axes.
fn from_dhd(v: DVec3) -> DVec3 {
    DVec3::new(v.y, v.z, v.x)
}

/// graspxr axes → DHD axes.
fn to_dhd(v: DVec3) -> DVec3 {
    DVec3::new(v.z, v.x, v.y)
}

fn fault_of(code: i32) -> ArmFault {
    match code {
        ffi::DHD_ERROR_COM | ffi::DHD_ERROR_TIMEOUT => ArmFault::CommError {
            code: "DHD_ERROR_COM",
        },
        ffi::DHD_ERROR_NO_DEVICE_FOUND | ffi::DHD_ERROR_NO_DRIVER_FOUND => ArmFault::NotFound,
        ffi::DHD_ERROR_DEVICE_IN_USE => ArmFault::AlreadyInitialised,
        ffi::DHD_ERROR_DEVICE_NOT_READY => ArmFault::CalibrationNeeded,
        _ => ArmFault::Device { code: "DHD_ERROR" },
    }
}

/// What a DHD device says about itself.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct DhdInfo {
    pub name: String,
    pub serial: String,
    pub system_type: i32,
    pub gripper: bool,
    pub wrist: bool,
}

impl DhdInfo {
    fn read(lib: &DhdLib, id: i8) -> Self {
        let mut name = lib.system_name(id);
        if name.is_empty() {
            name = format!("DHD device {id}");
        }
        Self {
            name,
            serial: lib.serial(id).map_or(String::new(), |s| s.to_string()),
            system_type: lib.system_type(id),
            gripper: lib.has_gripper(id),
            wrist: lib.has_wrist(id),
        }
    }

    pub fn entry(&self, max_force_n: f64) -> DeviceEntry {
        let mut e = DeviceEntry::ok("dhd", self.name.clone());
        e.model = if self.system_type == ffi::DHD_DEVICE_FALCON {
            "Novint Falcon".into()
        } else {
            format!("DHD type {}", self.system_type)
        };
        e.serial = self.serial.clone();
        e.with("gripper", self.gripper)
            .with("wrist", self.wrist)
            .with("max_force_n", max_force_n)
            .with("calibration", "ok")
    }
}

/// `graspxr devices` entries for kind `dhd`.
pub fn list() -> Vec<DeviceEntry> {
    let lib = match ffi::library() {
        Ok(l) => l,
        Err(e) => return vec![DeviceEntry::error("dhd", "libdhd", e)],
    };
    let n = lib.device_count();
    if n <= 0 {
        return vec![DeviceEntry::error(
            "dhd",
            "Force Dimension device",
            "none connected; plug it in and check the USB permissions (udev)",
        )];
    }
    let cap = DhdOptions::default().max_force_n;
    (0..n.min(16))
        .map(|i| match lib.open_id(i as i8) {
            Ok(id) => {
                let info = DhdInfo::read(lib, id);
                lib.close(id);
                info.entry(cap).with("library", &lib.path)
            }
            Err(code) => DeviceEntry::error(
                "dhd",
                format!("DHD device {i}"),
                DeviceFault::Arm(fault_of(code)),
            ),
        })
        .collect()
}

/// One DHD arm as the loop's device.
pub struct DhdArm {
    name: String,
    info: DhdInfo,
    lib: &'static DhdLib,
    id: i8,
    opts: DhdOptions,
    ramp: ForceRamp,
    quarantine: Quarantine,
    clutch: Clutch,
    clutch_key: ClutchKey,
    clutched: bool,
    faults: Arc<FaultBoard>,
    pointing: Option<Box<dyn PointingSource>>,
    dt: f64,
    /// The velocity guard has turned the forces off: how long the arm has been slow since.
    guard: Option<f64>,
    /// Last position (DHD frame), for the speed where the SDK has no velocity call.
    last_p: Option<DVec3>,
    /// Loop time, s (the sum of the `dt`s read with): DHD has no servo clock of ours.
    t_s: f64,
    /// Unplugged for good: the grasp ends (the hand opens), the force stays zero.
    lost: LostArm,
    closed: bool,
}

impl DhdArm {
    pub fn open(
        opts: &DhdOptions,
        pointing: Option<Box<dyn PointingSource>>,
    ) -> Result<Self, DhdOpenError> {
        let lib = ffi::library()?;
        let id = lib.open_id(opts.index).map_err(|code| DhdOpenError::Open {
            index: opts.index,
            fault: fault_of(code),
            why: lib.last_error_string(),
        })?;
        if let Err(code) = lib.enable_force(id, true) {
            lib.close(id);
            return Err(DhdOpenError::Open {
                index: opts.index,
                fault: fault_of(code),
                why: lib.last_error_string(),
            });
        }
        let _ = lib.set_force(id, [0.0; 3]);
        let info = DhdInfo::read(lib, id);
        Ok(Self {
            name: info.name.clone(),
            info,
            lib,
            id,
            opts: opts.clone(),
            ramp: ForceRamp::default(),
            quarantine: Quarantine::default(),
            clutch: Clutch::default(),
            clutch_key: ClutchKey::default(),
            clutched: false,
            faults: Arc::new(FaultBoard::default()),
            pointing,
            dt: 0.0,
            guard: None,
            last_p: None,
            t_s: 0.0,
            lost: LostArm::default(),
            closed: false,
        })
    }

    pub fn info(&self) -> &DhdInfo {
        &self.info
    }

    pub fn clutch_key(&self) -> ClutchKey {
        self.clutch_key.clone()
    }

    pub fn fault_watch(&self) -> FaultWatch {
        FaultWatch::new(self.faults.clone(), [self.name.clone(), self.name.clone()])
    }

    fn fail(&mut self, f: DeviceFault) -> DeviceFault {
        self.faults.report(0, f);
        self.ramp.restart();
        let _ = self.lib.set_force(self.id, [0.0; 3]);
        f
    }

    /// Whether forces are off because the velocity guard tripped (waiting to re-enable).
    pub fn guard_tripped(&self) -> bool {
        self.guard.is_some()
    }

    /// The velocity guard, once per tick with the raw position (DHD frame): a trip is a fault
    /// (zero, reported); afterwards forces are re-enabled once the arm is slow again, and
    /// ramp in from zero. Allocation-free (two SDK calls).
    fn velocity_guard(&mut self, p_dhd: DVec3, dt: f64) -> Result<(), DeviceFault> {
        let last = self.last_p.replace(p_dhd);
        let Some(slow_s) = self.guard else {
            let tripped = matches!(
                self.lib.status(self.id),
                Some(Ok(st)) if st[ffi::DHD_STATUS_FORCE] == 0
                    && st[ffi::DHD_STATUS_FORCEOFFCAUSE] == ffi::DHD_FORCEOFF_VELOCITY
            );
            if tripped {
                self.guard = Some(0.0);
                return Err(self.fail(DeviceFault::Arm(ArmFault::ExceededVelocity)));
            }
            return Ok(());
        };
        let speed = match self.lib.linear_velocity(self.id) {
            Some(Ok(v)) => DVec3::from_array(v).length(),
            _ => match last {
                Some(q) if dt > 0.0 => (p_dhd - q).length() / dt,
                _ => f64::INFINITY,
            },
        };
        let slow_s = if speed.is_finite() && speed < GUARD_SLOW_M_S {
            slow_s + dt.max(0.0)
        } else {
            0.0
        };
        self.guard = Some(slow_s);
        if slow_s >= GUARD_SLOW_FOR_S && self.lib.enable_force(self.id, true).is_ok() {
            self.guard = None;
            self.ramp.restart();
        }
        Ok(())
    }

    /// One reading of the arm; every failure is reported and zeroes the force ([`Self::fail`]).
    fn read_arm(&mut self, dt: f64) -> Result<FingertipInput, DeviceFault> {
        let p_dhd = match self.lib.position(self.id) {
            Ok(p) => DVec3::from_array(p),
            Err(code) => return Err(self.fail(DeviceFault::Arm(fault_of(code)))),
        };
        self.velocity_guard(p_dhd, dt)?;
        let p = from_dhd(p_dhd);
        if let Err(why) = self.quarantine.check(p) {
            return Err(self.fail(DeviceFault::Quarantined { why }));
        }
        let rot = match self.lib.orientation_frame(self.id) {
            Some(Ok(m)) if self.info.wrist => {
                // Row-major in the header: rows → the matrix's rows.
                DMat3::from_cols_array_2d(&m).transpose()
            }
            Some(Err(code)) if self.info.wrist => {
                return Err(self.fail(DeviceFault::Arm(fault_of(code))));
            }
            _ => DMat3::IDENTITY,
        };
        let gap = match self.lib.gripper_gap(self.id) {
            Some(Ok(g)) if self.info.gripper => g,
            Some(Err(code)) if self.info.gripper => {
                return Err(self.fail(DeviceFault::Arm(fault_of(code))));
            }
            _ => self.opts.aperture_m,
        };
        if !gap.is_finite() || !rot.is_finite() {
            return Err(self.fail(DeviceFault::Quarantined {
                why: "non-finite position",
            }));
        }
        let held = self.clutch_key.held() || self.lib.button(self.id, self.opts.clutch_button);
        let centre = p + self.opts.base_m;
        let c = self.clutch.update(centre, held);
        self.clutched = c.engaged;
        if c.released {
            self.ramp.restart();
        }
        let axis = from_dhd((rot * DVec3::Y).try_normalize().unwrap_or(DVec3::Y));
        let half = 0.5 * gap.max(0.0) * axis;
        let centre = centre + c.offset;
        Ok(FingertipInput {
            thumb: centre - half,
            index: centre + half,
            index_dir: self.pointing.as_mut().and_then(|s| s.direction()),
        })
    }

    fn close(&mut self) {
        if !self.closed {
            self.closed = true;
            let _ = self.lib.set_force(self.id, [0.0; 3]);
            let _ = self.lib.enable_force(self.id, false);
            self.lib.close(self.id);
        }
    }
}

impl HapticDevice for DhdArm {
    fn name(&self) -> &str {
        &self.name
    }

    fn read(&mut self, dt: f64) -> Result<FingertipInput, DeviceFault> {
        self.dt = dt;
        self.t_s += dt.max(0.0);
        match self.read_arm(dt) {
            Ok(u) => Ok(match self.lost.answered(dt) {
                Some(released) => released,
                None => self.lost.read(u),
            }),
            Err(f) => self.lost.fault(0, f, self.t_s, dt),
        }
    }

    fn write_forces(&mut self, forces: [DVec3; 2]) -> Result<(), DeviceFault> {
        let stop = super::arm::EMERGENCY_STOP.load(std::sync::atomic::Ordering::Relaxed);
        let f = if self.clutched || stop || self.guard.is_some() || self.lost.lost() {
            self.ramp.restart();
            DVec3::ZERO
        } else {
            let g = self.ramp.advance(self.dt);
            to_dhd(cap_force(
                (forces[0] + forces[1]) * g,
                self.opts.max_force_n,
            ))
        };
        self.lib
            .set_force(self.id, f.to_array())
            .map_err(|code| self.fail(DeviceFault::Arm(fault_of(code))))
    }

    fn zero_forces(&mut self) {
        self.ramp.restart();
        if !self.closed {
            let _ = self.lib.set_force(self.id, [0.0; 3]);
        }
    }
}

impl Drop for DhdArm {
    fn drop(&mut self) {
        self.close();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dhd_axes_turn_into_graspxrs_and_back() {
        // DHD +Y (user's right) is graspxr +X, +Z (up) is +Y, +X (toward the user) is +Z.
        assert_eq!(from_dhd(DVec3::Y), DVec3::X);
        assert_eq!(from_dhd(DVec3::Z), DVec3::Y);
        assert_eq!(from_dhd(DVec3::X), DVec3::Z);
        let v = DVec3::new(0.3, -1.2, 2.5);
        assert_eq!(to_dhd(from_dhd(v)), v);
        assert_eq!(
            fault_of(ffi::DHD_ERROR_COM),
            ArmFault::CommError {
                code: "DHD_ERROR_COM"
            }
        );
        assert_eq!(
            fault_of(ffi::DHD_ERROR_DEVICE_IN_USE),
            ArmFault::AlreadyInitialised
        );
    }
}
