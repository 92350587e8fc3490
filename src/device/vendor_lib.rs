//! Finding and opening a vendor's haptics library at run time (OpenHaptics' libHD, Force
//! Dimension's libdhd): the search order, the one `dlopen`, and the two ways it fails. The
//! vendors' own modules (`hd::ffi`, `dhd::ffi`) resolve their symbols from the library this
//! returns and turn [`OpenFailure`] into their own one-line error naming the install.
//!
//! Search order: a path the caller names first (tests, tools), then the path in the
//! vendor's environment variable, then the vendor's library names on the dynamic loader's
//! path. A path that exists but does not load is its own failure ([`OpenFailure::Unusable`]):
//! telling the user "not found" about a file they pointed at would send them the wrong way.

#![allow(unsafe_code)] // the device-FFI zone (DESIGN §2): this file dlopens vendor libraries
#![deny(clippy::undocumented_unsafe_blocks)]

/// Why no library could be opened.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum OpenFailure {
    /// Nothing loaded; `tried` lists the candidates, comma-separated.
    NotFound { tried: String },
    /// `path` exists but the loader refused it (`why`: its message).
    Unusable { path: String, why: String },
}

/// Opens the first loadable candidate: `first`, then `$env_var` (when set and not empty),
/// then each of `names`. Returns the library and the candidate it was opened from.
pub fn open_first(
    first: Option<String>,
    env_var: &str,
    names: &[&str],
) -> Result<(libloading::Library, String), OpenFailure> {
    let mut candidates: Vec<String> = first.into_iter().collect();
    if let Some(p) = std::env::var_os(env_var).filter(|p| !p.is_empty()) {
        candidates.push(p.to_string_lossy().into_owned());
    }
    candidates.extend(names.iter().map(|s| s.to_string()));
    let mut tried = Vec::new();
    for name in candidates {
        // SAFETY: opening a vendor haptics library runs its initialisers; libHD and libdhd
        // have no unusual ones (CHAI3D and the vendors' samples dlopen them the same way),
        // and a path from the caller or the environment is the user's explicit choice.
        match unsafe { libloading::Library::new(&name) } {
            Ok(lib) => return Ok((lib, name)),
            Err(e) => {
                if std::path::Path::new(&name).is_file() {
                    return Err(OpenFailure::Unusable {
                        path: name,
                        why: e.to_string(),
                    });
                }
                tried.push(name);
            }
        }
    }
    Err(OpenFailure::NotFound {
        tried: tried.join(", "),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nothing_to_open_lists_every_candidate_in_order() {
        let err = open_first(
            Some("/nonexistent/first.so".into()),
            "GRASPXR_TEST_VENDOR_LIB_UNSET",
            &["libgraspxr-no-such-a.so", "libgraspxr-no-such-b.so.1"],
        )
        .unwrap_err();
        assert_eq!(
            err,
            OpenFailure::NotFound {
                tried: "/nonexistent/first.so, libgraspxr-no-such-a.so, libgraspxr-no-such-b.so.1"
                    .into()
            }
        );
    }

    #[test]
    fn a_file_that_is_not_a_library_is_unusable_not_missing() {
        let dir = std::env::temp_dir().join(format!("graspxr-vendor-lib-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("libfake.so");
        std::fs::write(&path, b"not an ELF file").unwrap();
        let err = open_first(
            Some(path.to_string_lossy().into_owned()),
            "GRASPXR_TEST_VENDOR_LIB_UNSET",
            &["libgraspxr-no-such-a.so"],
        )
        .unwrap_err();
        let _ = std::fs::remove_dir_all(&dir);
        match err {
            OpenFailure::Unusable { path: p, why } => {
                assert_eq!(p, path.to_string_lossy());
                assert!(!why.is_empty());
            }
            other => panic!("expected Unusable, got {other:?}"),
        }
    }
}
