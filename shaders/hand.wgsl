// GPU-skinned hand (render::hand_pass): linear blend skinning with 4 influences per vertex
// (glTF), joint matrices = joint world · inverse bind, in the `joints` storage buffer (one
// block per hand of the frame; the draw's block starts at params.w). Translucent hands (the
// ghost) use the same shader with alpha < 1 in base_colour.

@vertex
fn vs_main(
    @builtin(view_index) view: u32,
    @location(0) position: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) joint: vec4<u32>,
    @location(3) weight: vec4<f32>,
) -> Varyings {
    let m = skin_matrix(joint, weight);
    let world = m * vec4<f32>(position, 1.0);
    var out: Varyings;
    out.clip = frame.views[view].view_proj * world;
    out.world = world.xyz;
    out.normal = (m * vec4<f32>(normal, 0.0)).xyz;
    out.uv = vec2<f32>(0.0, 0.0);
    out.view = view;
    return out;
}

@fragment
fn fs_main(in: Varyings) -> @location(0) vec4<f32> {
    return lit_fragment(in);
}
