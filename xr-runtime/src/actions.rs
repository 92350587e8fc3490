//! Actions: action sets, suggested bindings, attach, sync, state queries, action spaces
//! and haptics, all against the script's simulated controllers.
//!
//! The controllers are of one interaction profile (`controllers.profile`). Only the
//! app's suggested bindings *for that profile* bind; each bound component reads the
//! script's controller state at sync time (float from a click = 0/1, boolean from a value
//! = value > 0.5). Haptics are recorded in events.jsonl.

use crate::clock::now_ns;
use crate::ffi::{self, XrResult, xr_bool};
use crate::paths::{path_str, well_formed};
use crate::pose::Pose;
use crate::script::{Button, ControllerSample, Hand, Profile, Script};
use crate::session::SessionData;
use crate::state::{self, Event, Runtime};
use glam::DVec2;
use openxr_sys as xr;
use openxr_sys::Handle as _;
use std::collections::HashMap;
use std::ffi::c_char;

pub(crate) struct ActionSetData {
    pub(crate) instance: u64,
    name: String,
    localized: String,
    pub(crate) attached: bool,
}

pub(crate) struct ActionData {
    pub(crate) instance: u64,
    pub(crate) set: u64,
    name: String,
    localized: String,
    pub(crate) ty: xr::ActionType,
    pub(crate) subactions: Vec<u64>,
}

/// A bound input/output: which hand, which component (`input/trigger/value`), its path.
#[derive(Clone, Debug)]
pub(crate) struct Source {
    hand: Hand,
    component: String,
    path: u64,
}

#[derive(Clone, Copy, Debug, Default)]
struct ActState {
    active: bool,
    b: bool,
    f: f32,
    v: [f32; 2],
    changed: bool,
    last_change: i64,
}

#[derive(Default)]
pub(crate) struct SessionActions {
    attached: Option<Vec<u64>>,
    bindings: HashMap<u64, Vec<Source>>,
    profile: [Option<Profile>; 2],
    /// (action, slot) → state; slot 0 = any hand, 1 = left, 2 = right.
    states: HashMap<(u64, usize), ActState>,
}

/// Components of each profile (relative to `/user/hand/{left,right}/`).
fn components(p: Profile, hand: Hand) -> Vec<&'static str> {
    let mut c = vec!["input/grip/pose", "input/aim/pose", "output/haptic"];
    match p {
        Profile::KhrSimple => c.extend(["input/select/click", "input/menu/click"]),
        Profile::OculusTouch => {
            c.extend([
                "input/squeeze/value",
                "input/trigger/value",
                "input/trigger/touch",
                "input/thumbstick",
                "input/thumbstick/x",
                "input/thumbstick/y",
                "input/thumbstick/click",
                "input/thumbstick/touch",
                "input/thumbrest/touch",
            ]);
            match hand {
                Hand::Left => c.extend([
                    "input/x/click",
                    "input/x/touch",
                    "input/y/click",
                    "input/y/touch",
                    "input/menu/click",
                ]),
                Hand::Right => c.extend([
                    "input/a/click",
                    "input/a/touch",
                    "input/b/click",
                    "input/b/touch",
                    "input/system/click",
                ]),
            }
        }
        Profile::ValveIndex => c.extend([
            "input/system/click",
            "input/system/touch",
            "input/a/click",
            "input/a/touch",
            "input/b/click",
            "input/b/touch",
            "input/squeeze/value",
            "input/squeeze/force",
            "input/trigger/click",
            "input/trigger/value",
            "input/trigger/touch",
            "input/thumbstick",
            "input/thumbstick/x",
            "input/thumbstick/y",
            "input/thumbstick/click",
            "input/thumbstick/touch",
            "input/trackpad",
            "input/trackpad/x",
            "input/trackpad/y",
            "input/trackpad/force",
            "input/trackpad/touch",
        ]),
        Profile::HtcVive => c.extend([
            "input/system/click",
            "input/squeeze/click",
            "input/menu/click",
            "input/trigger/click",
            "input/trigger/value",
            "input/trackpad",
            "input/trackpad/x",
            "input/trackpad/y",
            "input/trackpad/click",
            "input/trackpad/touch",
        ]),
    }
    c
}

/// Accepts a component or its parent identifier (`input/trigger` for `…/value`).
fn component_ok(p: Profile, hand: Hand, comp: &str) -> bool {
    components(p, hand)
        .iter()
        .any(|c| *c == comp || c.strip_prefix(comp).is_some_and(|r| r.starts_with('/')))
}

fn split_binding(s: &str) -> Option<(Hand, &str)> {
    if let Some(r) = s.strip_prefix("/user/hand/left/") {
        Some((Hand::Left, r))
    } else {
        s.strip_prefix("/user/hand/right/")
            .map(|r| (Hand::Right, r))
    }
}

enum Val {
    B(bool),
    F(f64),
    V(DVec2),
    Pose(Pose),
    Haptic,
}

fn read(c: &ControllerSample, comp: &str) -> Option<Val> {
    let button = |b: Button| Val::B(c.pressed(b));
    let mut parts = comp.split('/');
    let (io, id, sub) = (parts.next()?, parts.next().unwrap_or(""), parts.next());
    if io == "output" {
        return (id == "haptic").then_some(Val::Haptic);
    }
    Some(match (id, sub) {
        ("grip", _) => Val::Pose(c.grip),
        ("aim", _) => Val::Pose(c.aim),
        ("trigger", None | Some("value")) => Val::F(c.trigger),
        ("trigger", Some("click")) => Val::B(c.pressed(Button::Trigger) || c.trigger > 0.5),
        ("trigger", Some("touch")) => Val::B(c.pressed(Button::Trigger) || c.trigger > 0.0),
        ("squeeze", None | Some("value") | Some("force")) => Val::F(c.squeeze),
        ("squeeze", Some("click")) => Val::B(c.pressed(Button::Squeeze) || c.squeeze > 0.5),
        ("thumbstick" | "trackpad", None) => Val::V(c.thumbstick),
        ("thumbstick" | "trackpad", Some("x")) => Val::F(c.thumbstick.x),
        ("thumbstick" | "trackpad", Some("y")) => Val::F(c.thumbstick.y),
        ("thumbstick" | "trackpad", Some("click")) => button(Button::Thumbstick),
        ("thumbstick" | "trackpad", Some("force")) => Val::F(if c.pressed(Button::Thumbstick) {
            1.0
        } else {
            0.0
        }),
        ("thumbstick" | "trackpad", Some("touch")) => {
            Val::B(c.pressed(Button::Thumbstick) || c.thumbstick != DVec2::ZERO)
        }
        ("thumbrest", _) => Val::B(false),
        (name, _) => button(Button::from_name(name)?),
    })
}

fn slot_of(rt: &Runtime, p: u64) -> XrResult<usize> {
    if p == 0 {
        return Ok(0);
    }
    match rt.paths.get(p) {
        Some("/user/hand/left") => Ok(1),
        Some("/user/hand/right") => Ok(2),
        Some("/user/head") | Some("/user/gamepad") => Ok(3),
        _ => Err(xr::Result::ERROR_PATH_UNSUPPORTED),
    }
}

fn slot_hand(slot: usize, h: Hand) -> bool {
    slot == 0 || slot == h as usize + 1
}

fn name_ok(s: &str) -> bool {
    !s.is_empty()
        && s.bytes()
            .all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b"-_.".contains(&b))
}

pub(crate) extern "system" fn create_action_set(
    instance: xr::Instance,
    info: *const xr::ActionSetCreateInfo,
    out: *mut xr::ActionSet,
) -> xr::Result {
    ffi::guard(|| {
        let mut rt = state::lock();
        rt.instance(instance)?;
        // SAFETY: app-provided input structure, type-checked; output checked for null.
        let (info, out) = unsafe { (ffi::input(info)?, ffi::out_ptr(out)?) };
        let name = ffi::array_str(&info.action_set_name)?.to_owned();
        let localized = ffi::array_str(&info.localized_action_set_name)?.to_owned();
        if !name_ok(&name) {
            return Err(xr::Result::ERROR_NAME_INVALID);
        }
        if localized.is_empty() {
            return Err(xr::Result::ERROR_LOCALIZED_NAME_INVALID);
        }
        let ih = instance.into_raw();
        let mine = || rt.action_sets.values().filter(move |s| s.instance == ih);
        if mine().any(|s| s.name == name) {
            return Err(xr::Result::ERROR_NAME_DUPLICATED);
        }
        if mine().any(|s| s.localized == localized) {
            return Err(xr::Result::ERROR_LOCALIZED_NAME_DUPLICATED);
        }
        let h = rt.new_handle();
        rt.action_sets.insert(
            h,
            ActionSetData {
                instance: ih,
                name,
                localized,
                attached: false,
            },
        );
        *out = xr::ActionSet::from_raw(h);
        Ok(xr::Result::SUCCESS)
    })
}

pub(crate) extern "system" fn destroy_action_set(set: xr::ActionSet) -> xr::Result {
    ffi::guard(|| {
        let mut rt = state::lock();
        rt.action_sets
            .remove(&set.into_raw())
            .ok_or(xr::Result::ERROR_HANDLE_INVALID)?;
        rt.actions.retain(|_, a| a.set != set.into_raw());
        Ok(xr::Result::SUCCESS)
    })
}

pub(crate) extern "system" fn create_action(
    set: xr::ActionSet,
    info: *const xr::ActionCreateInfo,
    out: *mut xr::Action,
) -> xr::Result {
    ffi::guard(|| {
        let mut rt = state::lock();
        let sh = set.into_raw();
        let s = rt
            .action_sets
            .get(&sh)
            .ok_or(xr::Result::ERROR_HANDLE_INVALID)?;
        let ih = s.instance;
        if s.attached {
            return Err(xr::Result::ERROR_ACTIONSETS_ALREADY_ATTACHED);
        }
        // SAFETY: app-provided input structure, type-checked; output checked for null.
        let (info, out) = unsafe { (ffi::input(info)?, ffi::out_ptr(out)?) };
        let name = ffi::array_str(&info.action_name)?.to_owned();
        let localized = ffi::array_str(&info.localized_action_name)?.to_owned();
        if !name_ok(&name) {
            return Err(xr::Result::ERROR_NAME_INVALID);
        }
        if localized.is_empty() {
            return Err(xr::Result::ERROR_LOCALIZED_NAME_INVALID);
        }
        if rt.actions.values().any(|a| a.set == sh && a.name == name) {
            return Err(xr::Result::ERROR_NAME_DUPLICATED);
        }
        if rt
            .actions
            .values()
            .any(|a| a.set == sh && a.localized == localized)
        {
            return Err(xr::Result::ERROR_LOCALIZED_NAME_DUPLICATED);
        }
        let valid_types = [
            xr::ActionType::BOOLEAN_INPUT,
            xr::ActionType::FLOAT_INPUT,
            xr::ActionType::VECTOR2F_INPUT,
            xr::ActionType::POSE_INPUT,
            xr::ActionType::VIBRATION_OUTPUT,
        ];
        if !valid_types.contains(&info.action_type) {
            return Err(xr::Result::ERROR_VALIDATION_FAILURE);
        }
        // SAFETY: count_subaction_paths paths per the spec's valid usage.
        let subs = unsafe { ffi::slice(info.subaction_paths, info.count_subaction_paths) }?;
        let mut subactions = Vec::new();
        for p in subs {
            let raw = p.into_raw();
            if slot_of(&rt, raw)? == 0 || subactions.contains(&raw) {
                return Err(xr::Result::ERROR_PATH_UNSUPPORTED);
            }
            subactions.push(raw);
        }
        let h = rt.new_handle();
        rt.actions.insert(
            h,
            ActionData {
                instance: ih,
                set: sh,
                name,
                localized,
                ty: info.action_type,
                subactions,
            },
        );
        *out = xr::Action::from_raw(h);
        Ok(xr::Result::SUCCESS)
    })
}

pub(crate) extern "system" fn destroy_action(action: xr::Action) -> xr::Result {
    ffi::guard(|| {
        let mut rt = state::lock();
        rt.actions
            .remove(&action.into_raw())
            .ok_or(xr::Result::ERROR_HANDLE_INVALID)?;
        Ok(xr::Result::SUCCESS)
    })
}

pub(crate) extern "system" fn suggest_interaction_profile_bindings(
    instance: xr::Instance,
    info: *const xr::InteractionProfileSuggestedBinding,
) -> xr::Result {
    ffi::guard(|| {
        let mut rt = state::lock();
        let ih = instance.into_raw();
        rt.instance(instance)?;
        // SAFETY: app-provided input structure, type-checked.
        let info = unsafe { ffi::input(info) }?;
        let prof_s = path_str(&rt, info.interaction_profile)?;
        let profile = Profile::ALL
            .into_iter()
            .find(|p| p.path() == prof_s)
            .ok_or(xr::Result::ERROR_PATH_UNSUPPORTED)?;
        // SAFETY: count_suggested_bindings elements per the spec's valid usage.
        let bindings =
            unsafe { ffi::slice(info.suggested_bindings, info.count_suggested_bindings) }?;
        if bindings.is_empty() {
            return Err(xr::Result::ERROR_VALIDATION_FAILURE);
        }
        let mut list = Vec::new();
        for b in bindings {
            let a = rt
                .actions
                .get(&b.action.into_raw())
                .ok_or(xr::Result::ERROR_HANDLE_INVALID)?;
            if a.instance != ih {
                return Err(xr::Result::ERROR_HANDLE_INVALID);
            }
            if rt.action_sets.get(&a.set).is_some_and(|s| s.attached) {
                return Err(xr::Result::ERROR_ACTIONSETS_ALREADY_ATTACHED);
            }
            let bs = path_str(&rt, b.binding)?;
            let (hand, comp) = split_binding(&bs).ok_or(xr::Result::ERROR_PATH_UNSUPPORTED)?;
            if !component_ok(profile, hand, comp) {
                return Err(xr::Result::ERROR_PATH_UNSUPPORTED);
            }
            list.push((b.action.into_raw(), b.binding.into_raw()));
        }
        let prof_atom = info.interaction_profile.into_raw();
        rt.instance(instance)?.suggested.insert(prof_atom, list);
        Ok(xr::Result::SUCCESS)
    })
}

pub(crate) extern "system" fn attach_session_action_sets(
    session: xr::Session,
    info: *const xr::SessionActionSetsAttachInfo,
) -> xr::Result {
    ffi::guard(|| {
        let mut guard = state::lock();
        let rt = &mut *guard;
        let sh = session.into_raw();
        let ih = rt.session(session)?.instance;
        if rt.sessions[&sh].actions.attached.is_some() {
            return Err(xr::Result::ERROR_ACTIONSETS_ALREADY_ATTACHED);
        }
        // SAFETY: app-provided input structure, type-checked.
        let info = unsafe { ffi::input(info) }?;
        // SAFETY: count_action_sets handles per the spec's valid usage.
        let sets = unsafe { ffi::slice(info.action_sets, info.count_action_sets) }?;
        if sets.is_empty() {
            return Err(xr::Result::ERROR_VALIDATION_FAILURE);
        }
        for s in sets {
            let d = rt
                .action_sets
                .get(&s.into_raw())
                .ok_or(xr::Result::ERROR_HANDLE_INVALID)?;
            if d.instance != ih {
                return Err(xr::Result::ERROR_HANDLE_INVALID);
            }
        }
        let set_ids: Vec<u64> = sets.iter().map(|s| s.into_raw()).collect();
        for id in &set_ids {
            if let Some(d) = rt.action_sets.get_mut(id) {
                d.attached = true;
            }
        }
        let inst = &rt.instances[&ih];
        let profile = inst.script.profile;
        let prof_atom = rt.paths.find(profile.path());
        let mut bindings: HashMap<u64, Vec<Source>> = HashMap::new();
        let mut bound_hands = [false; 2];
        if let Some(list) = prof_atom.and_then(|p| inst.suggested.get(&p)) {
            for &(action, path) in list {
                let Some(a) = rt.actions.get(&action) else {
                    continue;
                };
                if !set_ids.contains(&a.set) {
                    continue;
                }
                let Some(s) = rt.paths.get(path) else {
                    continue;
                };
                let Some((hand, comp)) = split_binding(s) else {
                    continue;
                };
                bound_hands[hand as usize] = true;
                bindings.entry(action).or_default().push(Source {
                    hand,
                    component: comp.to_owned(),
                    path,
                });
            }
        }
        let t;
        let frame;
        {
            let s = rt
                .sessions
                .get_mut(&sh)
                .ok_or(xr::Result::ERROR_HANDLE_INVALID)?;
            s.actions.attached = Some(set_ids);
            s.actions.bindings = bindings;
            for h in Hand::BOTH {
                s.actions.profile[h as usize] = bound_hands[h as usize].then_some(profile);
            }
            t = s.script_t(now_ns());
            frame = s.frame.ended;
        }
        let inst = rt
            .instances
            .get_mut(&ih)
            .ok_or(xr::Result::ERROR_HANDLE_INVALID)?;
        if bound_hands.iter().any(|&b| b) {
            inst.events.push_back(Event::ProfileChanged { session: sh });
            for h in Hand::BOTH {
                if bound_hands[h as usize] {
                    inst.log(t, frame, serde_json::json!({"event": "profile", "hand": h.name(), "profile": profile.path()}));
                }
            }
        }
        Ok(xr::Result::SUCCESS)
    })
}

pub(crate) extern "system" fn get_current_interaction_profile(
    session: xr::Session,
    top: xr::Path,
    out: *mut xr::InteractionProfileState,
) -> xr::Result {
    ffi::guard(|| {
        let mut rt = state::lock();
        let s = rt.session(session)?;
        if s.actions.attached.is_none() {
            return Err(xr::Result::ERROR_ACTIONSET_NOT_ATTACHED);
        }
        let profile = s.actions.profile;
        // SAFETY: app-provided output structure, type-checked.
        let out = unsafe { ffi::output(out) }?;
        let slot = slot_of(&rt, top.into_raw())?;
        let p = match slot {
            1 | 2 => profile[slot - 1],
            0 => return Err(xr::Result::ERROR_PATH_INVALID),
            _ => None,
        };
        out.interaction_profile = xr::Path::from_raw(p.map_or(0, |p| rt.paths.intern(p.path())));
        Ok(xr::Result::SUCCESS)
    })
}

/// The combined value of an action's sources (filtered to a slot) for its type.
fn evaluate(
    a: &ActionData,
    sources: &[Source],
    script: &Script,
    t: f64,
    slot: usize,
    hands_on: [bool; 2],
) -> Option<ActState> {
    let mut st = ActState::default();
    let mut any = false;
    for src in sources
        .iter()
        .filter(|s| slot_hand(slot, s.hand) && hands_on[s.hand as usize])
    {
        let c = script.controller(src.hand, t);
        let Some(v) = read(&c, &src.component) else {
            continue;
        };
        match (a.ty, v) {
            (xr::ActionType::BOOLEAN_INPUT, Val::B(b)) => st.b |= b,
            (xr::ActionType::BOOLEAN_INPUT, Val::F(f)) => st.b |= f > 0.5,
            (xr::ActionType::FLOAT_INPUT, Val::F(f)) => {
                if (f as f32).abs() > st.f.abs() {
                    st.f = f as f32
                }
            }
            (xr::ActionType::FLOAT_INPUT, Val::B(b)) => st.f = st.f.max(if b { 1.0 } else { 0.0 }),
            (xr::ActionType::VECTOR2F_INPUT, Val::V(v)) => {
                if v.length() as f32 > (st.v[0].hypot(st.v[1])) {
                    st.v = [v.x as f32, v.y as f32]
                }
            }
            (xr::ActionType::POSE_INPUT, Val::Pose(_)) => {}
            (xr::ActionType::VIBRATION_OUTPUT, Val::Haptic) => {}
            _ => continue,
        }
        any = true;
    }
    st.active = any;
    any.then_some(st)
}

pub(crate) extern "system" fn sync_actions(
    session: xr::Session,
    info: *const xr::ActionsSyncInfo,
) -> xr::Result {
    ffi::guard(|| {
        let mut guard = state::lock();
        let rt = &mut *guard;
        let sh = session.into_raw();
        let s = rt.session(session)?;
        let attached = s
            .actions
            .attached
            .clone()
            .ok_or(xr::Result::ERROR_ACTIONSET_NOT_ATTACHED)?;
        let focused = s.state == xr::SessionState::FOCUSED;
        // SAFETY: app-provided input structure, type-checked.
        let info = unsafe { ffi::input(info) }?;
        // SAFETY: count_active_action_sets elements per the spec's valid usage.
        let active = unsafe { ffi::slice(info.active_action_sets, info.count_active_action_sets) }?;
        // Which hands each active set is synced for.
        let mut set_hands: HashMap<u64, [bool; 2]> = HashMap::new();
        for a in active {
            let id = a.action_set.into_raw();
            if !rt.action_sets.contains_key(&id) {
                return Err(xr::Result::ERROR_HANDLE_INVALID);
            }
            if !attached.contains(&id) {
                return Err(xr::Result::ERROR_ACTIONSET_NOT_ATTACHED);
            }
            let slot = slot_of(rt, a.subaction_path.into_raw())?;
            let e = set_hands.entry(id).or_default();
            for h in Hand::BOTH {
                e[h as usize] |= slot_hand(slot, h);
            }
        }
        let s = rt
            .sessions
            .get_mut(&sh)
            .ok_or(xr::Result::ERROR_HANDLE_INVALID)?;
        let script = rt.instances[&s.instance].script.clone();
        let clock = s.clock(&script);
        let t = s.script_t(clock);
        let ids: Vec<u64> = rt
            .actions
            .iter()
            .filter(|(_, a)| attached.contains(&a.set))
            .map(|(&k, _)| k)
            .collect();
        for id in ids {
            let a = &rt.actions[&id];
            let hands_on = if focused {
                set_hands.get(&a.set).copied().unwrap_or([false; 2])
            } else {
                [false; 2]
            };
            let sources = s.actions.bindings.get(&id).cloned().unwrap_or_default();
            for slot in 0..4 {
                let prev = s
                    .actions
                    .states
                    .get(&(id, slot))
                    .copied()
                    .unwrap_or_default();
                let mut st = evaluate(a, &sources, &script, t, slot, hands_on).unwrap_or_default();
                let changed = prev.active
                    && st.active
                    && (prev.b != st.b || prev.f != st.f || prev.v != st.v);
                st.changed = changed;
                st.last_change = if changed || (st.active && !prev.active) {
                    clock
                } else {
                    prev.last_change
                };
                s.actions.states.insert((id, slot), st);
            }
        }
        Ok(if focused {
            xr::Result::SUCCESS
        } else {
            xr::Result::SESSION_NOT_FOCUSED
        })
    })
}

/// The checks every per-action call shares (xrGetActionState*, haptics): the session's
/// action sets are attached, the action is one of them and of type `ty`, and the subaction
/// path is one it was created with. Returns the subaction slot.
fn checked_action(
    rt: &mut Runtime,
    session: xr::Session,
    action: xr::Action,
    subaction: xr::Path,
    ty: xr::ActionType,
) -> XrResult<usize> {
    let s = rt.session(session)?;
    let attached = s
        .actions
        .attached
        .clone()
        .ok_or(xr::Result::ERROR_ACTIONSET_NOT_ATTACHED)?;
    let a = rt
        .actions
        .get(&action.into_raw())
        .ok_or(xr::Result::ERROR_HANDLE_INVALID)?;
    if !attached.contains(&a.set) {
        return Err(xr::Result::ERROR_ACTIONSET_NOT_ATTACHED);
    }
    if a.ty != ty {
        return Err(xr::Result::ERROR_ACTION_TYPE_MISMATCH);
    }
    let sub = subaction.into_raw();
    if sub != 0 && !a.subactions.contains(&sub) {
        return Err(xr::Result::ERROR_PATH_UNSUPPORTED);
    }
    slot_of(rt, sub)
}

/// Common checks of xrGetActionState*, then the synced state.
fn state_for(
    rt: &mut Runtime,
    session: xr::Session,
    info: &xr::ActionStateGetInfo,
    ty: xr::ActionType,
) -> XrResult<ActState> {
    let slot = checked_action(rt, session, info.action, info.subaction_path, ty)?;
    Ok(rt.sessions[&session.into_raw()]
        .actions
        .states
        .get(&(info.action.into_raw(), slot))
        .copied()
        .unwrap_or_default())
}

macro_rules! get_state {
    ($fname:ident, $out:ty, $ty:expr, |$st:ident, $o:ident| $fill:expr) => {
        pub(crate) extern "system" fn $fname(
            session: xr::Session,
            info: *const xr::ActionStateGetInfo,
            out: *mut $out,
        ) -> xr::Result {
            ffi::guard(|| {
                let mut rt = state::lock();
                rt.session(session)?;
                // SAFETY: app-provided input/output structures, type-checked.
                let (info, $o) = unsafe { (ffi::input(info)?, ffi::output(out)?) };
                let $st = state_for(&mut rt, session, info, $ty)?;
                $fill;
                Ok(xr::Result::SUCCESS)
            })
        }
    };
}

get_state!(
    get_action_state_boolean,
    xr::ActionStateBoolean,
    xr::ActionType::BOOLEAN_INPUT,
    |st, o| {
        o.current_state = xr_bool(st.active && st.b);
        o.changed_since_last_sync = xr_bool(st.changed);
        o.last_change_time = xr::Time::from_nanos(st.last_change);
        o.is_active = xr_bool(st.active);
    }
);
get_state!(
    get_action_state_float,
    xr::ActionStateFloat,
    xr::ActionType::FLOAT_INPUT,
    |st, o| {
        o.current_state = if st.active { st.f } else { 0.0 };
        o.changed_since_last_sync = xr_bool(st.changed);
        o.last_change_time = xr::Time::from_nanos(st.last_change);
        o.is_active = xr_bool(st.active);
    }
);
get_state!(
    get_action_state_vector2f,
    xr::ActionStateVector2f,
    xr::ActionType::VECTOR2F_INPUT,
    |st, o| {
        o.current_state = if st.active {
            xr::Vector2f {
                x: st.v[0],
                y: st.v[1],
            }
        } else {
            xr::Vector2f { x: 0.0, y: 0.0 }
        };
        o.changed_since_last_sync = xr_bool(st.changed);
        o.last_change_time = xr::Time::from_nanos(st.last_change);
        o.is_active = xr_bool(st.active);
    }
);
get_state!(
    get_action_state_pose,
    xr::ActionStatePose,
    xr::ActionType::POSE_INPUT,
    |st, o| {
        o.is_active = xr_bool(st.active);
    }
);

/// The STAGE pose an action space follows at script time `t` (None: inactive or untracked).
pub(crate) fn pose_source(
    s: &SessionData,
    script: &Script,
    paths: &crate::paths::PathTable,
    action: u64,
    sub: u64,
    t: f64,
) -> Option<Pose> {
    let want = match paths.get(sub) {
        _ if sub == 0 => None,
        Some("/user/hand/left") => Some(Hand::Left),
        Some("/user/hand/right") => Some(Hand::Right),
        _ => return None,
    };
    let slot = want.map_or(0, |h| h as usize + 1);
    if !s
        .actions
        .states
        .get(&(action, slot))
        .is_some_and(|st| st.active)
    {
        return None;
    }
    let src = s
        .actions
        .bindings
        .get(&action)?
        .iter()
        .find(|b| want.is_none_or(|h| h == b.hand))?;
    let c = script.controller(src.hand, t);
    if !c.tracked {
        return None;
    }
    match read(&c, &src.component)? {
        Val::Pose(p) => Some(p),
        _ => None,
    }
}

pub(crate) extern "system" fn enumerate_bound_sources_for_action(
    session: xr::Session,
    info: *const xr::BoundSourcesForActionEnumerateInfo,
    cap: u32,
    count: *mut u32,
    out: *mut xr::Path,
) -> xr::Result {
    ffi::guard(|| {
        let mut rt = state::lock();
        let s = rt.session(session)?;
        let attached = s
            .actions
            .attached
            .clone()
            .ok_or(xr::Result::ERROR_ACTIONSET_NOT_ATTACHED)?;
        // SAFETY: app-provided input structure, type-checked.
        let info = unsafe { ffi::input(info) }?;
        let sources: Vec<u64> = s
            .actions
            .bindings
            .get(&info.action.into_raw())
            .map(|v| v.iter().map(|b| b.path).collect())
            .unwrap_or_default();
        let a = rt
            .actions
            .get(&info.action.into_raw())
            .ok_or(xr::Result::ERROR_HANDLE_INVALID)?;
        if !attached.contains(&a.set) {
            return Err(xr::Result::ERROR_ACTIONSET_NOT_ATTACHED);
        }
        // SAFETY: two-call idiom over the app's array.
        unsafe {
            ffi::two_call(cap, count, out, sources.len(), |o, i| {
                *o = xr::Path::from_raw(sources[i]);
                Ok(())
            })
        }
    })
}

fn title(s: &str) -> String {
    let mut c = s.chars();
    c.next()
        .map(|f| f.to_uppercase().collect::<String>() + c.as_str())
        .unwrap_or_default()
}

pub(crate) extern "system" fn get_input_source_localized_name(
    session: xr::Session,
    info: *const xr::InputSourceLocalizedNameGetInfo,
    cap: u32,
    count: *mut u32,
    buf: *mut c_char,
) -> xr::Result {
    ffi::guard(|| {
        let mut rt = state::lock();
        let s = rt.session(session)?;
        if s.actions.attached.is_none() {
            return Err(xr::Result::ERROR_ACTIONSET_NOT_ATTACHED);
        }
        let profile = s.actions.profile.iter().flatten().next().copied();
        // SAFETY: app-provided input structure, type-checked.
        let info = unsafe { ffi::input(info) }?;
        let w = info.which_components;
        if w == xr::InputSourceLocalizedNameFlags::EMPTY {
            return Err(xr::Result::ERROR_VALIDATION_FAILURE);
        }
        let p = path_str(&rt, info.source_path)?;
        if !well_formed(&p) {
            return Err(xr::Result::ERROR_PATH_INVALID);
        }
        let (hand, comp) = split_binding(&p).ok_or(xr::Result::ERROR_PATH_UNSUPPORTED)?;
        let mut parts = Vec::new();
        if w.contains(xr::InputSourceLocalizedNameFlags::USER_PATH) {
            parts.push(format!("{} Hand", title(hand.name())));
        }
        if w.contains(xr::InputSourceLocalizedNameFlags::INTERACTION_PROFILE) {
            parts.push(profile.unwrap_or_default().localized().to_owned());
        }
        if w.contains(xr::InputSourceLocalizedNameFlags::COMPONENT) {
            let mut it = comp.split('/').skip(1);
            let id = it.next().unwrap_or("");
            let sub = it
                .next()
                .map(|s| format!(" {}", title(s)))
                .unwrap_or_default();
            parts.push(format!("{}{sub}", title(id)));
        }
        let name = parts.join(" ");
        // SAFETY: two-call idiom over the app's char buffer.
        unsafe { ffi::two_call_str(cap, count, buf, &name) }
    })
}

/// Hands a haptic action reaches (by its bindings, filtered by the subaction path).
fn haptic_hands(
    rt: &mut Runtime,
    session: xr::Session,
    info: &xr::HapticActionInfo,
) -> XrResult<Vec<Hand>> {
    let sh = session.into_raw();
    let slot = checked_action(
        rt,
        session,
        info.action,
        info.subaction_path,
        xr::ActionType::VIBRATION_OUTPUT,
    )?;
    let mut hands: Vec<Hand> = rt.sessions[&sh]
        .actions
        .bindings
        .get(&info.action.into_raw())
        .map(|v| {
            v.iter()
                .filter(|b| slot_hand(slot, b.hand))
                .map(|b| b.hand)
                .collect()
        })
        .unwrap_or_default();
    hands.dedup();
    Ok(hands)
}

pub(crate) extern "system" fn apply_haptic_feedback(
    session: xr::Session,
    info: *const xr::HapticActionInfo,
    feedback: *const xr::HapticBaseHeader,
) -> xr::Result {
    ffi::guard(|| {
        let mut rt = state::lock();
        // SAFETY: app-provided input structure, type-checked.
        let info = unsafe { ffi::input(info) }?;
        // SAFETY: a haptic structure starts with (ty, next); only vibrations are supported.
        let vib = unsafe { ffi::input(feedback as *const xr::HapticVibration) }?;
        let hands = haptic_hands(&mut rt, session, info)?;
        let (s, inst) = rt.session_and_instance(session)?;
        if s.state != xr::SessionState::FOCUSED {
            return Ok(xr::Result::SESSION_NOT_FOCUSED);
        }
        let t = s.script_t(s.clock(&inst.script));
        for h in hands {
            inst.log(
                t,
                s.frame.ended,
                serde_json::json!({
                    "event": "haptic",
                    "hand": h.name(),
                    "amplitude": vib.amplitude,
                    "duration_ns": vib.duration.as_nanos(),
                    "frequency_hz": vib.frequency,
                }),
            );
        }
        Ok(xr::Result::SUCCESS)
    })
}

pub(crate) extern "system" fn stop_haptic_feedback(
    session: xr::Session,
    info: *const xr::HapticActionInfo,
) -> xr::Result {
    ffi::guard(|| {
        let mut rt = state::lock();
        // SAFETY: app-provided input structure, type-checked.
        let info = unsafe { ffi::input(info) }?;
        let hands = haptic_hands(&mut rt, session, info)?;
        let (s, inst) = rt.session_and_instance(session)?;
        if s.state != xr::SessionState::FOCUSED {
            return Ok(xr::Result::SESSION_NOT_FOCUSED);
        }
        let t = s.script_t(s.clock(&inst.script));
        for h in hands {
            inst.log(
                t,
                s.frame.ended,
                serde_json::json!({"event": "haptic_stop", "hand": h.name()}),
            );
        }
        Ok(xr::Result::SUCCESS)
    })
}
