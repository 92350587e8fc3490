//! XrPath atoms: xrStringToPath / xrPathToString.

use crate::ffi::{self, XrResult};
use crate::state;
use openxr_sys as xr;
use std::collections::HashMap;
use std::ffi::c_char;

#[derive(Default)]
pub(crate) struct PathTable {
    by_str: HashMap<String, u64>,
    strs: Vec<String>,
}

impl PathTable {
    /// The atom for a well-formed path, creating it on first use.
    pub(crate) fn intern(&mut self, s: &str) -> u64 {
        if let Some(&p) = self.by_str.get(s) {
            return p;
        }
        self.strs.push(s.to_owned());
        let p = self.strs.len() as u64;
        self.by_str.insert(s.to_owned(), p);
        p
    }

    pub(crate) fn get(&self, p: u64) -> Option<&str> {
        (p as usize)
            .checked_sub(1)
            .and_then(|i| self.strs.get(i))
            .map(String::as_str)
    }

    /// The atom if the string was ever interned (lookups must not create paths).
    pub(crate) fn find(&self, s: &str) -> Option<u64> {
        self.by_str.get(s).copied()
    }
}

/// Spec "well-formed path": `/seg/seg`, segments of `[a-z0-9-_.]`, not `.`/`..`, no trailing `/`.
pub(crate) fn well_formed(s: &str) -> bool {
    if s.len() >= xr::MAX_PATH_LENGTH || !s.starts_with('/') || s.len() < 2 || s.ends_with('/') {
        return false;
    }
    s[1..].split('/').all(|seg| {
        !seg.is_empty()
            && seg != "."
            && seg != ".."
            && seg
                .bytes()
                .all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b"-_.".contains(&b))
    })
}

pub(crate) extern "system" fn string_to_path(
    instance: xr::Instance,
    s: *const c_char,
    path: *mut xr::Path,
) -> xr::Result {
    ffi::guard(|| {
        let mut rt = state::lock();
        rt.instance(instance)?;
        // SAFETY: the app passes a NUL-terminated string (checked for null).
        let s = unsafe { ffi::cstr(s) }?;
        // SAFETY: checked for null; the app's output.
        let out = unsafe { ffi::out_ptr(path) }?;
        if !well_formed(s) {
            return Err(xr::Result::ERROR_PATH_FORMAT_INVALID);
        }
        *out = xr::Path::from_raw(rt.paths.intern(s));
        Ok(xr::Result::SUCCESS)
    })
}

pub(crate) extern "system" fn path_to_string(
    instance: xr::Instance,
    path: xr::Path,
    cap: u32,
    count: *mut u32,
    buf: *mut c_char,
) -> xr::Result {
    ffi::guard(|| {
        let mut rt = state::lock();
        rt.instance(instance)?;
        let s = rt
            .paths
            .get(path.into_raw())
            .ok_or(xr::Result::ERROR_PATH_INVALID)?
            .to_owned();
        // SAFETY: two-call idiom over the app's buffer of `cap` chars.
        unsafe { ffi::two_call_str(cap, count, buf, &s) }
    })
}

/// Resolves a path atom to its string (XR_ERROR_PATH_INVALID for unknown atoms).
pub(crate) fn path_str(rt: &state::Runtime, p: xr::Path) -> XrResult<String> {
    rt.paths
        .get(p.into_raw())
        .map(str::to_owned)
        .ok_or(xr::Result::ERROR_PATH_INVALID)
}

#[cfg(test)]
mod tests {
    #[test]
    fn well_formed_paths() {
        assert!(super::well_formed("/user/hand/left"));
        assert!(super::well_formed(
            "/interaction_profiles/oculus/touch_controller"
        ));
        assert!(!super::well_formed("/user/hand/"));
        assert!(!super::well_formed("user/hand"));
        assert!(!super::well_formed("/User"));
        assert!(!super::well_formed("/a//b"));
        assert!(!super::well_formed("/a/../b"));
    }
}
