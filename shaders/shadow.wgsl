// Shadow map (render::shadow_pass): depth only, from the directional light.

@vertex
fn vs_static(@location(0) position: vec3<f32>) -> @builtin(position) vec4<f32> {
    return frame.light_view_proj * draw.model * vec4<f32>(position, 1.0);
}

@vertex
fn vs_skinned(
    @location(0) position: vec3<f32>,
    @location(2) joint: vec4<u32>,
    @location(3) weight: vec4<f32>,
) -> @builtin(position) vec4<f32> {
    let m = skin_matrix(joint, weight);
    return frame.light_view_proj * m * vec4<f32>(position, 1.0);
}
