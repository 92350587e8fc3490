//! Force Dimension DHD (libdhd), opened at run time: the entry points of the vendor's
//! `dhdc.h` that graspxr uses (checked against the SDK header, see
//! `../shared/notes/haptic-devices.md`) and a safe method per call. The one file of
//! `device::dhd` with `unsafe`.
//!
//! Every C function takes a trailing device id (`char ID`, C++ default −1 = the current
//! device); graspxr passes the id `dhdOpenID` returned. Functions return < 0 on error, the
//! reason then in `dhdErrorGetLast`. Search order: `GRASPXR_DHD_LIBRARY`, then `libdhd.so`,
//! `libdhd.so.3`; kept loaded for the process, like libHD.

#![allow(unsafe_code)] // the device-FFI zone (DESIGN §2): this file calls libdhd
#![deny(clippy::undocumented_unsafe_blocks)]

use crate::device::vendor_lib::OpenFailure;
use std::ffi::{CStr, c_char, c_int};
use std::sync::OnceLock;

// `dhd_errors` values used.
pub const DHD_NO_ERROR: c_int = 0;
pub const DHD_ERROR: c_int = 1;
pub const DHD_ERROR_COM: c_int = 2;
pub const DHD_ERROR_NO_DRIVER_FOUND: c_int = 4;
pub const DHD_ERROR_NO_DEVICE_FOUND: c_int = 5;
pub const DHD_ERROR_TIMEOUT: c_int = 7;
pub const DHD_ERROR_DEVICE_NOT_READY: c_int = 12;
pub const DHD_ERROR_DEVICE_IN_USE: c_int = 20;
pub const DHD_ON: u8 = 1;
pub const DHD_OFF: u8 = 0;
pub const DHD_DEVICE_FALCON: c_int = 60;
/// `dhdGetStatus` fills this many entries.
pub const DHD_MAX_STATUS: usize = 16;
/// Status entries: forces on, and why they went off.
pub const DHD_STATUS_FORCE: usize = 5;
pub const DHD_STATUS_FORCEOFFCAUSE: usize = 14;
/// Force-off cause: the velocity guard (the end effector moved too fast).
pub const DHD_FORCEOFF_VELOCITY: c_int = 2;

struct Fns {
    get_device_count: unsafe extern "C" fn() -> c_int,
    open_id: unsafe extern "C" fn(c_char) -> c_int,
    close: unsafe extern "C" fn(c_char) -> c_int,
    get_position: unsafe extern "C" fn(*mut f64, *mut f64, *mut f64, c_char) -> c_int,
    set_force: unsafe extern "C" fn(f64, f64, f64, c_char) -> c_int,
    error_get_last: unsafe extern "C" fn() -> c_int,
    // Optional: not every SDK version (or device) has them.
    error_get_last_str: Option<unsafe extern "C" fn() -> *const c_char>,
    get_system_name: Option<unsafe extern "C" fn(c_char) -> *const c_char>,
    get_system_type: Option<unsafe extern "C" fn(c_char) -> c_int>,
    get_serial_number: Option<unsafe extern "C" fn(*mut u16, c_char) -> c_int>,
    enable_force: Option<unsafe extern "C" fn(u8, c_char) -> c_int>,
    has_gripper: Option<unsafe extern "C" fn(c_char) -> bool>,
    has_wrist: Option<unsafe extern "C" fn(c_char) -> bool>,
    get_gripper_gap: Option<unsafe extern "C" fn(*mut f64, c_char) -> c_int>,
    get_orientation_frame: Option<unsafe extern "C" fn(*mut [f64; 3], c_char) -> c_int>,
    get_button: Option<unsafe extern "C" fn(c_int, c_char) -> c_int>,
    get_status: Option<unsafe extern "C" fn(*mut c_int, c_char) -> c_int>,
    get_linear_velocity:
        Option<unsafe extern "C" fn(*mut f64, *mut f64, *mut f64, c_char) -> c_int>,
}

pub struct DhdLib {
    pub path: String,
    fns: Fns,
    _lib: libloading::Library,
}

#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum DhdLoadError {
    #[error(
        "Force Dimension libdhd not found (tried {tried}); install the Force Dimension SDK (libdhd.so.3), or set GRASPXR_DHD_LIBRARY to libdhd.so"
    )]
    NotFound { tried: String },
    #[error("{path}: {why}; is this the Force Dimension libdhd (SDK 3.x)?")]
    Unusable { path: String, why: String },
}

pub const LIBRARY_NAMES: [&str; 2] = ["libdhd.so", "libdhd.so.3"];

/// The process's libdhd (see `hd::ffi::library`: kept after the first success).
pub fn library() -> Result<&'static DhdLib, DhdLoadError> {
    library_with(None)
}

/// The process's libdhd, opened from `path` if none is open yet (tests that point at a
/// library without setting the environment); afterwards whatever is open.
pub fn library_from(path: &std::path::Path) -> Result<&'static DhdLib, DhdLoadError> {
    library_with(Some(path.to_string_lossy().into_owned()))
}

fn library_with(first: Option<String>) -> Result<&'static DhdLib, DhdLoadError> {
    static LIB: OnceLock<DhdLib> = OnceLock::new();
    if let Some(lib) = LIB.get() {
        return Ok(lib);
    }
    let lib = open(first)?;
    Ok(LIB.get_or_init(|| lib))
}

fn open(first: Option<String>) -> Result<DhdLib, DhdLoadError> {
    match crate::device::vendor_lib::open_first(first, "GRASPXR_DHD_LIBRARY", &LIBRARY_NAMES) {
        Ok((lib, path)) => resolve(lib, path),
        Err(OpenFailure::NotFound { tried }) => Err(DhdLoadError::NotFound { tried }),
        Err(OpenFailure::Unusable { path, why }) => Err(DhdLoadError::Unusable { path, why }),
    }
}

fn resolve(lib: libloading::Library, path: String) -> Result<DhdLib, DhdLoadError> {
    let missing = |sym: &str, e: libloading::Error| DhdLoadError::Unusable {
        path: path.clone(),
        why: format!("no symbol {sym} ({e})"),
    };
    macro_rules! sym {
        ($name:literal) => {{
            // SAFETY: the type is the one `dhdc.h` declares for the symbol; the pointer is
            // copied out and stays valid because the library is never unloaded.
            let s = unsafe { lib.get(concat!($name, "\0").as_bytes()) };
            *s.map_err(|e| missing($name, e))?
        }};
    }
    macro_rules! opt {
        ($name:literal) => {{
            // SAFETY: as `sym!`.
            let s = unsafe { lib.get(concat!($name, "\0").as_bytes()) };
            s.ok().map(|s| *s)
        }};
    }
    let fns = Fns {
        get_device_count: sym!("dhdGetDeviceCount"),
        open_id: sym!("dhdOpenID"),
        close: sym!("dhdClose"),
        get_position: sym!("dhdGetPosition"),
        set_force: sym!("dhdSetForce"),
        error_get_last: sym!("dhdErrorGetLast"),
        error_get_last_str: opt!("dhdErrorGetLastStr"),
        get_system_name: opt!("dhdGetSystemName"),
        get_system_type: opt!("dhdGetSystemType"),
        get_serial_number: opt!("dhdGetSerialNumber"),
        enable_force: opt!("dhdEnableForce"),
        has_gripper: opt!("dhdHasGripper"),
        has_wrist: opt!("dhdHasWrist"),
        get_gripper_gap: opt!("dhdGetGripperGap"),
        get_orientation_frame: opt!("dhdGetOrientationFrame"),
        get_button: opt!("dhdGetButton"),
        get_status: opt!("dhdGetStatus"),
        get_linear_velocity: opt!("dhdGetLinearVelocity"),
    };
    Ok(DhdLib {
        path,
        fns,
        _lib: lib,
    })
}

/// Copies a library-owned C string (set-up only).
fn owned(p: *const c_char) -> String {
    if p.is_null() {
        return String::new();
    }
    // SAFETY: a non-null result of the DHD string functions is NUL-terminated and valid
    // until the next call; it is copied at once.
    unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
}

impl DhdLib {
    pub fn device_count(&self) -> i32 {
        // SAFETY: no arguments.
        unsafe { (self.fns.get_device_count)() }
    }

    /// `dhdOpenID(index)`: the device id, or the error number.
    pub fn open_id(&self, index: i8) -> Result<i8, c_int> {
        // SAFETY: plain value argument.
        let id = unsafe { (self.fns.open_id)(index as c_char) };
        if id < 0 {
            Err(self.last_error())
        } else {
            Ok(id as i8)
        }
    }

    pub fn close(&self, id: i8) {
        // SAFETY: plain value argument.
        unsafe { (self.fns.close)(id as c_char) };
    }

    pub fn last_error(&self) -> c_int {
        // SAFETY: no arguments.
        unsafe { (self.fns.error_get_last)() }
    }

    pub fn last_error_string(&self) -> String {
        match self.fns.error_get_last_str {
            // SAFETY: no arguments; the string is copied by `owned`.
            Some(f) => owned(unsafe { f() }),
            None => format!("error {}", self.last_error()),
        }
    }

    pub fn system_name(&self, id: i8) -> String {
        match self.fns.get_system_name {
            // SAFETY: plain value argument; the string is copied by `owned`.
            Some(f) => owned(unsafe { f(id as c_char) }),
            None => String::new(),
        }
    }

    pub fn system_type(&self, id: i8) -> i32 {
        // SAFETY: plain value argument.
        self.fns
            .get_system_type
            .map_or(-1, |f| unsafe { f(id as c_char) })
    }

    pub fn serial(&self, id: i8) -> Option<u16> {
        let f = self.fns.get_serial_number?;
        let mut sn = 0u16;
        // SAFETY: `sn` is a valid ushort to write.
        let r = unsafe { f(&mut sn, id as c_char) };
        (r >= 0).then_some(sn)
    }

    pub fn enable_force(&self, id: i8, on: bool) -> Result<(), c_int> {
        let Some(f) = self.fns.enable_force else {
            return Ok(());
        };
        // SAFETY: plain value arguments.
        let r = unsafe { f(if on { DHD_ON } else { DHD_OFF }, id as c_char) };
        if r < 0 {
            Err(self.last_error())
        } else {
            Ok(())
        }
    }

    /// Position, m (device frame).
    pub fn position(&self, id: i8) -> Result<[f64; 3], c_int> {
        let mut p = [f64::NAN; 3];
        let [x, y, z] = &mut p;
        // SAFETY: three valid doubles to write.
        let r = unsafe { (self.fns.get_position)(x, y, z, id as c_char) };
        if r < 0 { Err(self.last_error()) } else { Ok(p) }
    }

    pub fn set_force(&self, id: i8, f: [f64; 3]) -> Result<(), c_int> {
        // SAFETY: plain value arguments.
        let r = unsafe { (self.fns.set_force)(f[0], f[1], f[2], id as c_char) };
        if r < 0 {
            Err(self.last_error())
        } else {
            Ok(())
        }
    }

    pub fn has_gripper(&self, id: i8) -> bool {
        // SAFETY: plain value argument.
        self.fns
            .has_gripper
            .is_some_and(|f| unsafe { f(id as c_char) })
    }

    pub fn has_wrist(&self, id: i8) -> bool {
        // SAFETY: plain value argument.
        self.fns
            .has_wrist
            .is_some_and(|f| unsafe { f(id as c_char) })
    }

    /// Gripper opening, m (`None` without a gripper).
    pub fn gripper_gap(&self, id: i8) -> Option<Result<f64, c_int>> {
        let f = self.fns.get_gripper_gap?;
        let mut g = f64::NAN;
        // SAFETY: one valid double to write.
        let r = unsafe { f(&mut g, id as c_char) };
        Some(if r < 0 { Err(self.last_error()) } else { Ok(g) })
    }

    /// The end effector's rotation, row-major 3×3 (`None` without the call).
    pub fn orientation_frame(&self, id: i8) -> Option<Result<[[f64; 3]; 3], c_int>> {
        let f = self.fns.get_orientation_frame?;
        let mut m = [[f64::NAN; 3]; 3];
        // SAFETY: `m` is the `double[3][3]` the header declares.
        let r = unsafe { f(m.as_mut_ptr(), id as c_char) };
        Some(if r < 0 { Err(self.last_error()) } else { Ok(m) })
    }

    pub fn button(&self, id: i8, index: i32) -> bool {
        // SAFETY: plain value arguments.
        self.fns
            .get_button
            .is_some_and(|f| unsafe { f(index as c_int, id as c_char) } > 0)
    }

    /// The `DHD_STATUS_*` entries (`None` without the call).
    pub fn status(&self, id: i8) -> Option<Result<[c_int; DHD_MAX_STATUS], c_int>> {
        let f = self.fns.get_status?;
        let mut st = [0 as c_int; DHD_MAX_STATUS];
        // SAFETY: `st` is the `int status[DHD_MAX_STATUS]` the header declares.
        let r = unsafe { f(st.as_mut_ptr(), id as c_char) };
        Some(if r < 0 {
            Err(self.last_error())
        } else {
            Ok(st)
        })
    }

    /// End-effector velocity, m/s (device frame; `None` without the call).
    pub fn linear_velocity(&self, id: i8) -> Option<Result<[f64; 3], c_int>> {
        let f = self.fns.get_linear_velocity?;
        let mut v = [f64::NAN; 3];
        let [x, y, z] = &mut v;
        // SAFETY: three valid doubles to write.
        let r = unsafe { f(x, y, z, id as c_char) };
        Some(if r < 0 { Err(self.last_error()) } else { Ok(v) })
    }
}
