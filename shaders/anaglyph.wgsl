// Red–cyan anaglyph of a 2-layer (left, right) stereo image: red from the left eye, green and
// blue from the right. Full-screen triangle, no vertex buffer.

@group(2) @binding(0) var eyes: texture_2d_array<f32>;
@group(2) @binding(1) var eyes_sampler: sampler;

struct AnaglyphOut {
    @builtin(position) position: vec4<f32>,
    @location(0) uv: vec2<f32>,
};

@vertex
fn anaglyph_vs(@builtin(vertex_index) i: u32) -> AnaglyphOut {
    let uv = vec2<f32>(f32((i << 1u) & 2u), f32(i & 2u));
    var out: AnaglyphOut;
    // Vulkan clip space has +Y down, so uv (0,0) is the top-left of the image.
    out.position = vec4<f32>(uv * 2.0 - 1.0, 0.0, 1.0);
    out.uv = uv;
    return out;
}

@fragment
fn anaglyph_fs(in: AnaglyphOut) -> @location(0) vec4<f32> {
    let left = textureSample(eyes, eyes_sampler, in.uv, 0);
    let right = textureSample(eyes, eyes_sampler, in.uv, 1);
    return vec4<f32>(left.r, right.g, right.b, 1.0);
}
