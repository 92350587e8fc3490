//! The session's state machine: what the app does on each XrSessionState.
//!
//! OpenXR drives the session (spec §9.3): READY → the app begins the session and runs the
//! frame loop; SYNCHRONIZED → frames are timed but not shown; VISIBLE → shown, input goes
//! elsewhere; FOCUSED → shown with input; STOPPING → the app ends the session; LOSS_PENDING
//! → the session is lost (headset unplugged), it is destroyed; EXITING → the runtime wants
//! the app gone. The app asks for an exit (Ctrl-C, window-less quit, an error) with
//! xrRequestExitSession while running, which leads through STOPPING like a runtime
//! request, so every way out ends the session cleanly. Pure logic: the headset app calls
//! the OpenXR functions each [`Step`] names; tests walk every state.

/// XrSessionState, ours (so this module and its tests need no runtime).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub enum Phase {
    Unknown,
    Idle,
    Ready,
    Synchronized,
    Visible,
    Focused,
    Stopping,
    LossPending,
    Exiting,
}

impl Phase {
    pub fn from_xr(s: openxr::SessionState) -> Self {
        use openxr::SessionState as S;
        match s {
            S::IDLE => Phase::Idle,
            S::READY => Phase::Ready,
            S::SYNCHRONIZED => Phase::Synchronized,
            S::VISIBLE => Phase::Visible,
            S::FOCUSED => Phase::Focused,
            S::STOPPING => Phase::Stopping,
            S::LOSS_PENDING => Phase::LossPending,
            S::EXITING => Phase::Exiting,
            _ => Phase::Unknown,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Phase::Unknown => "UNKNOWN",
            Phase::Idle => "IDLE",
            Phase::Ready => "READY",
            Phase::Synchronized => "SYNCHRONIZED",
            Phase::Visible => "VISIBLE",
            Phase::Focused => "FOCUSED",
            Phase::Stopping => "STOPPING",
            Phase::LossPending => "LOSS_PENDING",
            Phase::Exiting => "EXITING",
        }
    }
}

/// What the app must do now.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Step {
    Nothing,
    /// xrBeginSession(PRIMARY_STEREO), then run the frame loop.
    Begin,
    /// xrEndSession; stop the frame loop.
    End,
    /// xrRequestExitSession (the session is running; STOPPING follows).
    RequestExit,
    /// Destroy the session and leave.
    Exit,
}

/// Why the session ended, for the run's one-line exit message.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub enum ExitReason {
    /// The app asked (Ctrl-C, frame limit, panel).
    App,
    /// The runtime asked (EXITING without an app request: the user quit from the system UI).
    Runtime,
    /// LOSS_PENDING: the headset went away.
    Lost,
    /// Something failed; the error says what.
    Error,
}

#[derive(Clone, Debug)]
pub struct Lifecycle {
    phase: Phase,
    running: bool,
    exit_asked: Option<ExitReason>,
    done: Option<ExitReason>,
    /// Every state entered, in order (reports and tests).
    pub history: Vec<Phase>,
}

impl Default for Lifecycle {
    fn default() -> Self {
        Self::new()
    }
}

impl Lifecycle {
    pub fn new() -> Self {
        Self {
            phase: Phase::Unknown,
            running: false,
            exit_asked: None,
            done: None,
            history: Vec::new(),
        }
    }

    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// Between xrBeginSession and xrEndSession: the frame loop must run (wait/begin/end),
    /// even when nothing is shown, or the runtime cannot advance the states.
    pub fn running(&self) -> bool {
        self.running
    }

    /// Whether frames are displayed (render them; else submit no layers).
    pub fn visible(&self) -> bool {
        matches!(self.phase, Phase::Visible | Phase::Focused)
    }

    /// Whether input is ours (actions are only active when focused).
    pub fn focused(&self) -> bool {
        self.phase == Phase::Focused
    }

    /// Set once the app should leave, with why.
    pub fn finished(&self) -> Option<ExitReason> {
        self.done
    }

    /// A session state change arrived.
    pub fn on_state(&mut self, s: Phase) -> Step {
        self.phase = s;
        self.history.push(s);
        match s {
            Phase::Ready => {
                if self.exit_asked.is_some() {
                    // Asked to leave before the session ever ran: nothing to end.
                    self.done = self.exit_asked;
                    Step::Exit
                } else {
                    self.running = true;
                    Step::Begin
                }
            }
            Phase::Stopping => {
                self.running = false;
                Step::End
            }
            Phase::LossPending => {
                self.running = false;
                self.done = Some(ExitReason::Lost);
                Step::Exit
            }
            Phase::Exiting => {
                self.running = false;
                self.done = Some(self.exit_asked.unwrap_or(ExitReason::Runtime));
                Step::Exit
            }
            Phase::Idle => {
                // After STOPPING → IDLE following our own request the runtime may still send
                // EXITING; some runtimes do not, so leave here when we asked.
                if let Some(r) = self.exit_asked
                    && !self.running
                    && self.history.contains(&Phase::Stopping)
                {
                    self.done = Some(r);
                    return Step::Exit;
                }
                Step::Nothing
            }
            Phase::Synchronized | Phase::Visible | Phase::Focused | Phase::Unknown => Step::Nothing,
        }
    }

    /// The app wants out (Ctrl-C, frame limit, an error).
    pub fn request_exit(&mut self, why: ExitReason) -> Step {
        if self.done.is_some() {
            return Step::Nothing;
        }
        let first = self.exit_asked.is_none();
        self.exit_asked.get_or_insert(why);
        if self.running {
            if first {
                Step::RequestExit
            } else {
                Step::Nothing
            }
        } else {
            self.done = self.exit_asked;
            Step::Exit
        }
    }

    /// The instance is going away (XrEventDataInstanceLossPending).
    pub fn instance_lost(&mut self) -> Step {
        self.running = false;
        self.done = Some(ExitReason::Lost);
        Step::Exit
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_runtime_requested_exit_walks_every_state_and_ends_the_session() {
        let mut l = Lifecycle::new();
        assert_eq!(l.on_state(Phase::Idle), Step::Nothing);
        assert_eq!(l.on_state(Phase::Ready), Step::Begin);
        assert!(l.running() && !l.visible());
        assert_eq!(l.on_state(Phase::Synchronized), Step::Nothing);
        assert!(!l.visible());
        assert_eq!(l.on_state(Phase::Visible), Step::Nothing);
        assert!(l.visible() && !l.focused());
        assert_eq!(l.on_state(Phase::Focused), Step::Nothing);
        assert!(l.focused());
        assert_eq!(l.on_state(Phase::Visible), Step::Nothing);
        assert!(!l.focused());
        assert_eq!(l.on_state(Phase::Focused), Step::Nothing);
        assert_eq!(l.on_state(Phase::Stopping), Step::End);
        assert!(!l.running());
        assert_eq!(l.on_state(Phase::Idle), Step::Nothing);
        assert_eq!(l.finished(), None);
        assert_eq!(l.on_state(Phase::Exiting), Step::Exit);
        assert_eq!(l.finished(), Some(ExitReason::Runtime));
    }

    #[test]
    fn an_app_exit_while_running_goes_through_stopping() {
        let mut l = Lifecycle::new();
        l.on_state(Phase::Idle);
        l.on_state(Phase::Ready);
        l.on_state(Phase::Focused);
        assert_eq!(l.request_exit(ExitReason::App), Step::RequestExit);
        // A second Ctrl-C does not ask twice.
        assert_eq!(l.request_exit(ExitReason::App), Step::Nothing);
        assert_eq!(l.on_state(Phase::Stopping), Step::End);
        assert_eq!(l.on_state(Phase::Idle), Step::Exit);
        assert_eq!(l.finished(), Some(ExitReason::App));
    }

    #[test]
    fn an_exit_before_the_session_runs_leaves_at_once() {
        let mut l = Lifecycle::new();
        l.on_state(Phase::Idle);
        assert_eq!(l.request_exit(ExitReason::App), Step::Exit);
        assert_eq!(l.finished(), Some(ExitReason::App));
    }

    #[test]
    fn loss_pending_destroys_the_session() {
        let mut l = Lifecycle::new();
        l.on_state(Phase::Ready);
        l.on_state(Phase::Focused);
        assert_eq!(l.on_state(Phase::LossPending), Step::Exit);
        assert!(!l.running());
        assert_eq!(l.finished(), Some(ExitReason::Lost));
        assert_eq!(l.request_exit(ExitReason::App), Step::Nothing);
    }

    #[test]
    fn an_error_exit_is_reported_as_such() {
        let mut l = Lifecycle::new();
        l.on_state(Phase::Ready);
        assert_eq!(l.request_exit(ExitReason::Error), Step::RequestExit);
        l.on_state(Phase::Stopping);
        assert_eq!(l.on_state(Phase::Exiting), Step::Exit);
        assert_eq!(l.finished(), Some(ExitReason::Error));
    }
}
