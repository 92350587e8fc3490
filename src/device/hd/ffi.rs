//! OpenHaptics HDAPI (libHD), opened at run time: the types and constants of the vendor's
//! `hdDefines.h` / `hdDevice.h` / `hdScheduler.h` (values checked against the real headers,
//! see `../shared/notes/haptic-devices.md`), the resolved entry points, and a safe method per
//! call. This is the one file of `device::hd` with `unsafe`; everything above it is safe.
//!
//! The library is opened once per process and never unloaded (the vendor driver misbehaves
//! when reloaded, and the scheduler thread it starts runs code from it until the process
//! ends): [`library`] keeps it in a process-wide `OnceLock`. Search order:
//! `GRASPXR_HD_LIBRARY` (a path), then `libHD.so`, `libHD.so.3`, `libHD.so.3.4.0` on the
//! dynamic loader's path. On Linux the header's calling-convention macros are empty: plain C.

#![allow(unsafe_code)] // the device-FFI zone (DESIGN §2): this file calls libHD
#![deny(clippy::undocumented_unsafe_blocks)]

use crate::device::vendor_lib::OpenFailure;
use std::ffi::{CStr, CString, c_char, c_int, c_void};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::OnceLock;

pub type Hhd = u32;
pub type HdEnum = u32;
pub type HdError = u32;
pub type HdSchedulerHandle = std::ffi::c_ulong;
pub type HdCallbackCode = u32;

/// `HDErrorInfo`: three fields, returned by value.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct HdErrorInfo {
    pub error_code: HdError,
    pub internal_error_code: c_int,
    pub hhd: Hhd,
}

pub const HD_CALLBACK_DONE: HdCallbackCode = 0;
pub const HD_CALLBACK_CONTINUE: HdCallbackCode = 1;
pub const HD_INVALID_HANDLE: Hhd = 0xFFFF_FFFF;
pub const HD_DEFAULT_SCHEDULER_PRIORITY: u16 = 0x7FFF;
/// Highest priority: the servo callback runs before any other in a scheduler tick.
pub const HD_MAX_SCHEDULER_PRIORITY: u16 = 0xFFFF;

// Errors.
pub const HD_SUCCESS: HdError = 0x0000;
pub const HD_INVALID_ENUM: HdError = 0x0100;
pub const HD_INVALID_VALUE: HdError = 0x0101;
pub const HD_INVALID_OPERATION: HdError = 0x0102;
pub const HD_BAD_HANDLE: HdError = 0x0104;
pub const HD_WARM_MOTORS: HdError = 0x0200;
pub const HD_EXCEEDED_MAX_FORCE: HdError = 0x0201;
pub const HD_EXCEEDED_MAX_FORCE_IMPULSE: HdError = 0x0202;
pub const HD_EXCEEDED_MAX_VELOCITY: HdError = 0x0203;
pub const HD_FORCE_ERROR: HdError = 0x0204;
pub const HD_DEVICE_FAULT: HdError = 0x0300;
pub const HD_DEVICE_ALREADY_INITIATED: HdError = 0x0301;
pub const HD_COMM_ERROR: HdError = 0x0302;
pub const HD_COMM_CONFIG_ERROR: HdError = 0x0303;
pub const HD_TIMER_ERROR: HdError = 0x0304;
pub const HD_ILLEGAL_BEGIN: HdError = 0x0400;
pub const HD_ILLEGAL_END: HdError = 0x0401;
pub const HD_FRAME_ERROR: HdError = 0x0402;
pub const HD_INVALID_PRIORITY: HdError = 0x0500;
pub const HD_SCHEDULER_FULL: HdError = 0x0501;
pub const HD_INVALID_LICENSE: HdError = 0x0600;

// Parameters.
pub const HD_CURRENT_BUTTONS: HdEnum = 0x2000;
pub const HD_CURRENT_POSITION: HdEnum = 0x2050;
pub const HD_CURRENT_VELOCITY: HdEnum = 0x2051;
pub const HD_CURRENT_TRANSFORM: HdEnum = 0x2052;
pub const HD_CURRENT_GIMBAL_ANGLES: HdEnum = 0x2150;
pub const HD_DEVICE_MODEL_TYPE: HdEnum = 0x2501;
pub const HD_DEVICE_VENDOR: HdEnum = 0x2503;
pub const HD_DEVICE_SERIAL_NUMBER: HdEnum = 0x2504;
pub const HD_MAX_WORKSPACE_DIMENSIONS: HdEnum = 0x2550;
pub const HD_USABLE_WORKSPACE_DIMENSIONS: HdEnum = 0x2551;
pub const HD_CALIBRATION_STYLE: HdEnum = 0x2555;
pub const HD_UPDATE_RATE: HdEnum = 0x2600;
pub const HD_NOMINAL_MAX_FORCE: HdEnum = 0x2603;
pub const HD_NOMINAL_MAX_CONTINUOUS_FORCE: HdEnum = 0x2604;
pub const HD_CURRENT_FORCE: HdEnum = 0x2700;

// Capabilities.
pub const HD_FORCE_OUTPUT: HdEnum = 0x4000;
pub const HD_MAX_FORCE_CLAMPING: HdEnum = 0x4001;
pub const HD_FORCE_RAMPING: HdEnum = 0x4002;
pub const HD_SOFTWARE_FORCE_LIMIT: HdEnum = 0x4003;

// Calibration.
pub const HD_CALIBRATION_OK: HdEnum = 0x5000;
pub const HD_CALIBRATION_NEEDS_UPDATE: HdEnum = 0x5001;
pub const HD_CALIBRATION_NEEDS_MANUAL_INPUT: HdEnum = 0x5002;
pub const HD_CALIBRATION_ENCODER_RESET: i32 = 1 << 0;
pub const HD_CALIBRATION_AUTO: i32 = 1 << 1;
pub const HD_CALIBRATION_INKWELL: i32 = 1 << 2;

// Buttons.
pub const HD_DEVICE_BUTTON_1: i32 = 1 << 0;
pub const HD_DEVICE_BUTTON_2: i32 = 1 << 1;

type CallbackFn = extern "C" fn(*mut c_void) -> HdCallbackCode;

/// The entry points graspxr uses, resolved once.
struct Fns {
    init_device: unsafe extern "C" fn(*const c_char) -> Hhd,
    make_current_device: unsafe extern "C" fn(Hhd),
    disable_device: unsafe extern "C" fn(Hhd),
    begin_frame: unsafe extern "C" fn(Hhd),
    end_frame: unsafe extern "C" fn(Hhd),
    get_error: unsafe extern "C" fn() -> HdErrorInfo,
    enable: unsafe extern "C" fn(HdEnum),
    disable: unsafe extern "C" fn(HdEnum),
    is_enabled: unsafe extern "C" fn(HdEnum) -> u8,
    get_doublev: unsafe extern "C" fn(HdEnum, *mut f64),
    get_integerv: unsafe extern "C" fn(HdEnum, *mut c_int),
    get_string: unsafe extern "C" fn(HdEnum) -> *const c_char,
    set_doublev: unsafe extern "C" fn(HdEnum, *const f64),
    start_scheduler: unsafe extern "C" fn(),
    stop_scheduler: unsafe extern "C" fn(),
    set_scheduler_rate: unsafe extern "C" fn(std::ffi::c_ulong),
    schedule_asynchronous: unsafe extern "C" fn(CallbackFn, *mut c_void, u16) -> HdSchedulerHandle,
    unschedule: unsafe extern "C" fn(HdSchedulerHandle),
    check_calibration: unsafe extern "C" fn() -> HdEnum,
    update_calibration: unsafe extern "C" fn(HdEnum),
}

/// libHD, opened and resolved.
pub struct HdLib {
    /// Where it was found (for `graspxr devices`).
    pub path: String,
    fns: Fns,
    // Kept for the process: never unloaded (see the module docs).
    _lib: libloading::Library,
}

/// Why libHD could not be used: one line naming the fix.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum HdLoadError {
    #[error(
        "OpenHaptics libHD not found (tried {tried}); install OpenHaptics and the Touch device driver (libHD.so.3.4.0), or set GRASPXR_HD_LIBRARY to libHD.so"
    )]
    NotFound { tried: String },
    #[error("{path}: {why}; is this the OpenHaptics libHD (3.4, amd64)?")]
    Unusable { path: String, why: String },
}

/// Names tried after `GRASPXR_HD_LIBRARY`.
pub const LIBRARY_NAMES: [&str; 3] = ["libHD.so", "libHD.so.3", "libHD.so.3.4.0"];

/// The process's libHD: opened on the first call, kept (never unloaded) after the first
/// success. A failure is not kept, so installing the library (or setting the variable)
/// and asking again works.
pub fn library() -> Result<&'static HdLib, HdLoadError> {
    library_with(None)
}

/// The process's libHD, opened from `path` if none is open yet (tests and tools that point
/// at a library without setting the environment); afterwards whatever is open.
pub fn library_from(path: &std::path::Path) -> Result<&'static HdLib, HdLoadError> {
    library_with(Some(path.to_string_lossy().into_owned()))
}

fn library_with(first: Option<String>) -> Result<&'static HdLib, HdLoadError> {
    static LIB: OnceLock<HdLib> = OnceLock::new();
    if let Some(lib) = LIB.get() {
        return Ok(lib);
    }
    let lib = open(first)?;
    Ok(LIB.get_or_init(|| lib))
}

fn open(first: Option<String>) -> Result<HdLib, HdLoadError> {
    match crate::device::vendor_lib::open_first(first, "GRASPXR_HD_LIBRARY", &LIBRARY_NAMES) {
        Ok((lib, path)) => resolve(lib, path),
        Err(OpenFailure::NotFound { tried }) => Err(HdLoadError::NotFound { tried }),
        Err(OpenFailure::Unusable { path, why }) => Err(HdLoadError::Unusable { path, why }),
    }
}

fn resolve(lib: libloading::Library, path: String) -> Result<HdLib, HdLoadError> {
    let missing = |sym: &str, e: libloading::Error| HdLoadError::Unusable {
        path: path.clone(),
        why: format!("no symbol {sym} ({e})"),
    };
    macro_rules! sym {
        ($name:literal) => {{
            // SAFETY: the symbol's type is the one the vendor header declares for it (see
            // the constants above and `../shared/notes/haptic-devices.md`); the pointer is
            // copied out and stays valid because the library is never unloaded.
            let s = unsafe { lib.get(concat!($name, "\0").as_bytes()) };
            *s.map_err(|e| missing($name, e))?
        }};
    }
    let fns = Fns {
        init_device: sym!("hdInitDevice"),
        make_current_device: sym!("hdMakeCurrentDevice"),
        disable_device: sym!("hdDisableDevice"),
        begin_frame: sym!("hdBeginFrame"),
        end_frame: sym!("hdEndFrame"),
        get_error: sym!("hdGetError"),
        enable: sym!("hdEnable"),
        disable: sym!("hdDisable"),
        is_enabled: sym!("hdIsEnabled"),
        get_doublev: sym!("hdGetDoublev"),
        get_integerv: sym!("hdGetIntegerv"),
        get_string: sym!("hdGetString"),
        set_doublev: sym!("hdSetDoublev"),
        start_scheduler: sym!("hdStartScheduler"),
        stop_scheduler: sym!("hdStopScheduler"),
        set_scheduler_rate: sym!("hdSetSchedulerRate"),
        schedule_asynchronous: sym!("hdScheduleAsynchronous"),
        unschedule: sym!("hdUnschedule"),
        check_calibration: sym!("hdCheckCalibration"),
        update_calibration: sym!("hdUpdateCalibration"),
    };
    Ok(HdLib {
        path,
        fns,
        _lib: lib,
    })
}

/// Safe calls. HDAPI validates handles and parameters itself (a bad one pushes an error on
/// its stack, read with [`HdLib::get_error`]); the buffers passed are sized for the largest
/// value each parameter returns (16 doubles: a transform).
impl HdLib {
    /// `hdInitDevice(name)`; `None` = `HD_DEFAULT_DEVICE`. `Err` = the error stack's top.
    pub fn init_device(&self, name: Option<&str>) -> Result<Hhd, HdErrorInfo> {
        let c = name.map(|n| CString::new(n.replace('\0', "")).unwrap_or_default());
        let ptr = c.as_ref().map_or(std::ptr::null(), |c| c.as_ptr());
        // SAFETY: `ptr` is null (the default device) or a NUL-terminated string that
        // outlives the call.
        let h = unsafe { (self.fns.init_device)(ptr) };
        let e = self.get_error();
        if h == HD_INVALID_HANDLE || e.error_code != HD_SUCCESS {
            self.drain_errors();
            return Err(if e.error_code == HD_SUCCESS {
                HdErrorInfo {
                    error_code: HD_DEVICE_FAULT,
                    ..e
                }
            } else {
                e
            });
        }
        Ok(h)
    }

    pub fn make_current(&self, h: Hhd) {
        // SAFETY: plain value argument; an invalid handle is reported on the error stack.
        unsafe { (self.fns.make_current_device)(h) }
    }

    pub fn disable_device(&self, h: Hhd) {
        // SAFETY: plain value argument.
        unsafe { (self.fns.disable_device)(h) }
    }

    pub fn begin_frame(&self, h: Hhd) {
        // SAFETY: plain value argument.
        unsafe { (self.fns.begin_frame)(h) }
    }

    pub fn end_frame(&self, h: Hhd) {
        // SAFETY: plain value argument.
        unsafe { (self.fns.end_frame)(h) }
    }

    /// The top of the error stack (`error_code == HD_SUCCESS` when empty).
    pub fn get_error(&self) -> HdErrorInfo {
        // SAFETY: no arguments; the struct is returned by value with the header's layout.
        unsafe { (self.fns.get_error)() }
    }

    /// Pops errors until the stack is empty (at most 64), returning how many there were.
    pub fn drain_errors(&self) -> usize {
        (0..64)
            .take_while(|_| self.get_error().error_code != HD_SUCCESS)
            .count()
    }

    pub fn enable(&self, cap: HdEnum) {
        // SAFETY: plain value argument.
        unsafe { (self.fns.enable)(cap) }
    }

    pub fn disable(&self, cap: HdEnum) {
        // SAFETY: plain value argument.
        unsafe { (self.fns.disable)(cap) }
    }

    pub fn is_enabled(&self, cap: HdEnum) -> bool {
        // SAFETY: plain value argument.
        unsafe { (self.fns.is_enabled)(cap) != 0 }
    }

    /// `hdGetDoublev` into a 16-double buffer (the largest parameter); returns it.
    pub fn get_doubles(&self, param: HdEnum) -> [f64; 16] {
        let mut v = [f64::NAN; 16];
        // SAFETY: `v` holds 16 doubles, the most any parameter writes (a 4×4 transform).
        unsafe { (self.fns.get_doublev)(param, v.as_mut_ptr()) };
        v
    }

    pub fn get_integers(&self, param: HdEnum) -> [c_int; 16] {
        let mut v = [0; 16];
        // SAFETY: as [`Self::get_doubles`]: 16 ints is more than any parameter writes.
        unsafe { (self.fns.get_integerv)(param, v.as_mut_ptr()) };
        v
    }

    /// `hdGetString` copied out (allocates: set-up only, never in the servo callback).
    pub fn get_string(&self, param: HdEnum) -> String {
        // SAFETY: plain value argument; the result is null or a NUL-terminated string owned
        // by the library, valid at least until the next call, and copied at once.
        unsafe {
            let p = (self.fns.get_string)(param);
            if p.is_null() {
                String::new()
            } else {
                CStr::from_ptr(p).to_string_lossy().into_owned()
            }
        }
    }

    /// `hdSetDoublev` with three values (a force).
    pub fn set_doubles3(&self, param: HdEnum, v: [f64; 3]) {
        // SAFETY: the parameters set with three doubles (force, torque) read three.
        unsafe { (self.fns.set_doublev)(param, v.as_ptr()) }
    }

    pub fn start_scheduler(&self) {
        // SAFETY: no arguments.
        unsafe { (self.fns.start_scheduler)() }
    }

    pub fn stop_scheduler(&self) {
        // SAFETY: no arguments.
        unsafe { (self.fns.stop_scheduler)() }
    }

    pub fn set_scheduler_rate(&self, hz: u32) {
        // SAFETY: plain value argument.
        unsafe { (self.fns.set_scheduler_rate)(hz as std::ffi::c_ulong) }
    }

    pub fn unschedule(&self, h: HdSchedulerHandle) {
        // SAFETY: plain value argument (a handle the scheduler gave out).
        unsafe { (self.fns.unschedule)(h) }
    }

    pub fn check_calibration(&self) -> HdEnum {
        // SAFETY: no arguments; applies to the current device.
        unsafe { (self.fns.check_calibration)() }
    }

    pub fn update_calibration(&self, style: i32) {
        // SAFETY: plain value argument; applies to the current device.
        unsafe { (self.fns.update_calibration)(style as HdEnum) }
    }

    /// Schedules `state`'s [`ServoCallback::frame`] as an asynchronous callback at the
    /// highest priority. `state` is moved to the heap and leaked: the scheduler thread holds
    /// a pointer to it for as long as the vendor library may call it — a stop that never
    /// returns, or a callback the driver runs once more after `hdUnschedule`, must not find
    /// it freed. One small state per opened set of arms, once per process in practice.
    pub fn schedule_servo<T: ServoCallback>(&self, state: T) -> HdSchedulerHandle {
        let ptr: *mut T = Box::into_raw(Box::new(state));
        // SAFETY: `trampoline::<T>` has the header's callback signature and receives `ptr`,
        // which is never freed (see above) and reached from no other thread.
        unsafe {
            (self.fns.schedule_asynchronous)(
                trampoline::<T>,
                ptr.cast::<c_void>(),
                HD_MAX_SCHEDULER_PRIORITY,
            )
        }
    }
}

/// The state an asynchronous servo callback runs on; the scheduler's thread owns it alone.
pub trait ServoCallback: Send + 'static {
    /// One servo tick: `true` = call again (`HD_CALLBACK_CONTINUE`), `false` = done.
    fn frame(&mut self) -> bool;
    /// Called instead of continuing when [`Self::frame`] panicked: zero the force.
    fn after_panic(&mut self);
}

/// The C entry point: never lets a panic cross into the vendor's code.
extern "C" fn trampoline<T: ServoCallback>(data: *mut c_void) -> HdCallbackCode {
    if data.is_null() {
        return HD_CALLBACK_DONE;
    }
    // SAFETY: `data` is the pointer `schedule_servo` leaked for this callback: valid for the
    // rest of the process, and only this scheduler thread ever dereferences it (HDAPI runs
    // the callbacks of one scheduler on its one thread, never two at once).
    let state = unsafe { &mut *data.cast::<T>() };
    match catch_unwind(AssertUnwindSafe(|| state.frame())) {
        Ok(true) => HD_CALLBACK_CONTINUE,
        Ok(false) => HD_CALLBACK_DONE,
        Err(_) => {
            let _ = catch_unwind(AssertUnwindSafe(|| state.after_panic()));
            HD_CALLBACK_DONE
        }
    }
}
