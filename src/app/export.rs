//! A take's contact audio for `graspxr audio` and the demo: wiring between the take file
//! and the audio synthesis (which reads tick records only and knows nothing of takes).

use crate::take::format::Take;

/// The take's contact audio (clicks and friction, see [`crate::audio`]) rendered offline,
/// with a quarter second after the last record for the sounds to ring out.
pub fn render_contact_audio(
    take: &Take,
    sample_rate: u32,
) -> Result<crate::audio::OfflineRender, crate::audio::AudioError> {
    let params = crate::audio::AudioParams::default();
    crate::audio::render_records(&take.frames, &take_masses(take), sample_rate, 0.25, params)
}

/// Object masses of a take for contact audio; fixed scenery as 0 (infinitely heavy).
pub fn take_masses(take: &Take) -> Vec<f64> {
    take.header
        .objects
        .iter()
        .map(|o| if o.fixed { 0.0 } else { o.mass_kg })
        .collect()
}
