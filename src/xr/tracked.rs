//! The tracked controller as the calibration's reference points (`graspxr calibrate`).
//!
//! A session that shows nothing: the frame loop runs (the runtime advances the session
//! only while frames are submitted) with no layers, and each frame yields the right
//! controller's aim-pose origin — the controller's tip, which the user holds against the
//! haptic arm's thimble — and its trigger, in the STAGE frame at the frame's display time.
//! Times are the runtime's display times, so a scripted haptic device advanced by their
//! differences stays in step with a scripted runtime.

use super::input::XrInput;
use super::lifecycle::ExitReason;
use super::{Lifecycle, Phase, Step, XrError, XrSystem};
use crate::colocate::{TrackedFrame, TrackedSource};
use crate::gpu::{ContextOptions, GpuContext};
use glam::DVec3;
use openxr as xr;

pub struct XrTrackedController {
    // Drop order: input and space, then the session's objects, the GPU, the instance.
    input: XrInput,
    stage: xr::Space,
    stream: xr::FrameStream<xr::Vulkan>,
    waiter: xr::FrameWaiter,
    session: xr::Session<xr::Vulkan>,
    _ctx: GpuContext,
    lifecycle: Lifecycle,
    events: xr::EventDataBuffer,
    system: XrSystem,
}

impl XrTrackedController {
    pub fn open(system: XrSystem) -> Result<Self, XrError> {
        let ctx =
            super::vulkan::context(&system.instance, system.system, &ContextOptions::default())?;
        let (session, waiter, stream) = system.create_session(&ctx)?;
        let stage = session
            .create_reference_space(xr::ReferenceSpaceType::STAGE, xr::Posef::IDENTITY)
            .or_else(|_| {
                session.create_reference_space(xr::ReferenceSpaceType::LOCAL, xr::Posef::IDENTITY)
            })
            .map_err(|e| XrError::Call {
                call: "xrCreateReferenceSpace",
                result: e,
            })?;
        let input = XrInput::new(&system.instance, &session, false)?;
        Ok(Self {
            input,
            stage,
            stream,
            waiter,
            session,
            _ctx: ctx,
            lifecycle: Lifecycle::new(),
            events: xr::EventDataBuffer::new(),
            system,
        })
    }

    fn step(&mut self, step: Step) -> Result<(), XrError> {
        let r = match step {
            Step::Begin => self
                .session
                .begin(xr::ViewConfigurationType::PRIMARY_STEREO)
                .map(|_| ()),
            Step::End => self.session.end().map(|_| ()),
            Step::RequestExit => self.session.request_exit(),
            Step::Exit | Step::Nothing => Ok(()),
        };
        r.map_err(|e| XrError::Call {
            call: "xrBeginSession/xrEndSession/xrRequestExitSession",
            result: e,
        })
    }

    fn frame(&mut self) -> Result<Option<TrackedFrame>, XrError> {
        loop {
            while let Some(event) =
                self.system
                    .instance
                    .poll_event(&mut self.events)
                    .map_err(|e| XrError::Call {
                        call: "xrPollEvent",
                        result: e,
                    })?
            {
                let step = match event {
                    xr::Event::SessionStateChanged(e) => {
                        self.lifecycle.on_state(Phase::from_xr(e.state()))
                    }
                    xr::Event::InstanceLossPending(_) => self.lifecycle.instance_lost(),
                    _ => Step::Nothing,
                };
                self.step(step)?;
            }
            if self.lifecycle.finished().is_some() {
                return Ok(None);
            }
            if !self.lifecycle.running() {
                std::thread::sleep(std::time::Duration::from_millis(5));
                continue;
            }
            let state = self.waiter.wait().map_err(|e| XrError::Call {
                call: "xrWaitFrame",
                result: e,
            })?;
            self.stream.begin().map_err(|e| XrError::Call {
                call: "xrBeginFrame",
                result: e,
            })?;
            let time = state.predicted_display_time;
            let input =
                self.input
                    .read(&self.session, &self.stage, time, self.lifecycle.focused())?;
            self.stream
                .end(time, xr::EnvironmentBlendMode::OPAQUE, &[])
                .map_err(|e| XrError::Call {
                    call: "xrEndFrame",
                    result: e,
                })?;
            if !self.lifecycle.focused() {
                continue;
            }
            let right = &input.hands[1];
            let tip = right
                .aim
                .or(right.grip)
                .map_or(DVec3::NAN, |p| p.translation);
            return Ok(Some(TrackedFrame {
                time_s: time.as_nanos() as f64 * 1e-9,
                tip,
                trigger: right.trigger >= 0.5,
            }));
        }
    }

    /// Ends the session (when the calibration is done before the runtime ends it).
    pub fn close(mut self) {
        if self.lifecycle.request_exit(ExitReason::App) == Step::RequestExit {
            let _ = self.session.request_exit();
            // Let the runtime walk STOPPING → IDLE → EXITING.
            for _ in 0..200 {
                match self.frame() {
                    Ok(Some(_)) => {}
                    _ => break,
                }
            }
        }
    }
}

impl TrackedSource for XrTrackedController {
    fn next(&mut self) -> Result<Option<TrackedFrame>, String> {
        self.frame().map_err(|e| e.to_string())
    }
}
