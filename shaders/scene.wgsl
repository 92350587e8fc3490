// Lit scene pass: rigid meshes with metallic-roughness materials (render::scene_pass).

@vertex
fn vs_main(
    @builtin(view_index) view: u32,
    @location(0) position: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) uv: vec2<f32>,
) -> Varyings {
    return rigid_varyings(view, position, normal, uv);
}

@fragment
fn fs_main(in: Varyings) -> @location(0) vec4<f32> {
    return lit_fragment(in);
}
