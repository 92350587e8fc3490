// Shared by every shader (build.rs prepends this file). Layout mirrors render::uniforms.
// Units: metres, world frame +Y up (glTF). Colours are linear; the sRGB attachment encodes.

struct View {
    view_proj: mat4x4<f32>,
    eye: vec4<f32>,
}

struct Frame {
    views: array<View, 2>,
    light_view_proj: mat4x4<f32>,
    // xyz: unit direction towards the light; w: 1 when the shadow map is valid.
    light_dir: vec4<f32>,
    light_colour: vec4<f32>,
    ambient: vec4<f32>,
    // Colour the hand is tinted towards by the GPR confidence (params.z).
    tint_colour: vec4<f32>,
}

// Per draw: 96 bytes, inside Vulkan's guaranteed 128 bytes of push constants.
struct Draw {
    model: mat4x4<f32>,
    base_colour: vec4<f32>,
    // x metallic, y roughness, z tint amount, w first joint matrix of a skinned draw
    params: vec4<f32>,
}

@group(0) @binding(0) var<uniform> frame: Frame;
@group(0) @binding(1) var shadow_map: texture_depth_2d;
@group(0) @binding(2) var shadow_sampler: sampler_comparison;
@group(0) @binding(3) var<storage, read> joints: array<mat4x4<f32>>;
@group(1) @binding(0) var base_texture: texture_2d<f32>;
@group(1) @binding(1) var base_sampler: sampler;

var<immediate> draw: Draw;

struct Varyings {
    @builtin(position) clip: vec4<f32>,
    @location(0) world: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) uv: vec2<f32>,
    @location(3) @interpolate(flat) view: u32,
}

const PI: f32 = 3.14159265;

// The vertex stage of a rigid mesh (scene objects, the environment, overlays): world-space
// position and normal by this draw's model matrix, projected by the view's camera.
fn rigid_varyings(view: u32, position: vec3<f32>, normal: vec3<f32>, uv: vec2<f32>) -> Varyings {
    let world = draw.model * vec4<f32>(position, 1.0);
    var out: Varyings;
    out.clip = frame.views[view].view_proj * world;
    out.world = world.xyz;
    out.normal = (draw.model * vec4<f32>(normal, 0.0)).xyz;
    out.uv = uv;
    out.view = view;
    return out;
}

// Linear blend skinning (4 influences, glTF) with this draw's joint matrices, which start at
// joints[params.w] (one block of MAX_JOINTS per hand drawn in the frame).
fn skin_matrix(j: vec4<u32>, w: vec4<f32>) -> mat4x4<f32> {
    let b = u32(draw.params.w + 0.5);
    return joints[b + j.x] * w.x + joints[b + j.y] * w.y + joints[b + j.z] * w.z + joints[b + j.w] * w.w;
}

fn shadow_factor(world: vec3<f32>, n: vec3<f32>) -> f32 {
    if frame.light_dir.w < 0.5 {
        return 1.0;
    }
    // Normal offset against acne on surfaces grazing the light.
    let p = frame.light_view_proj * vec4<f32>(world + n * 0.002, 1.0);
    let ndc = p.xyz / p.w;
    let uv = ndc.xy * 0.5 + vec2<f32>(0.5, 0.5);
    if uv.x < 0.0 || uv.x > 1.0 || uv.y < 0.0 || uv.y > 1.0 || ndc.z > 1.0 {
        return 1.0;
    }
    // One linear-filtered comparison: the hardware's 2x2 PCF.
    return textureSampleCompareLevel(shadow_map, shadow_sampler, uv, ndc.z - 0.0015);
}

// Metallic-roughness BRDF (glTF 2.0 appendix B): GGX distribution, Smith-Schlick
// visibility, Schlick Fresnel, Lambert diffuse; one directional light plus ambient.
fn shade(base: vec3<f32>, metallic: f32, roughness: f32, world: vec3<f32>, normal: vec3<f32>, view: u32) -> vec3<f32> {
    var n = normalize(normal);
    let v = normalize(frame.views[view].eye.xyz - world);
    if dot(n, v) < 0.0 {
        n = -n;
    }
    let l = frame.light_dir.xyz;
    let h = normalize(l + v);
    let a = max(roughness * roughness, 0.002);
    let nl = max(dot(n, l), 0.0);
    let nv = max(dot(n, v), 1e-4);
    let nh = max(dot(n, h), 0.0);
    let vh = max(dot(v, h), 0.0);
    let f0 = mix(vec3<f32>(0.04, 0.04, 0.04), base, metallic);
    let m = 1.0 - vh;
    let m2 = m * m;
    let fresnel = f0 + (vec3<f32>(1.0, 1.0, 1.0) - f0) * (m2 * m2 * m);
    let q = nh * nh * (a * a - 1.0) + 1.0;
    let d = a * a / (PI * q * q);
    let k = a * 0.5;
    let vis = 1.0 / ((nl * (1.0 - k) + k) * (nv * (1.0 - k) + k) * 4.0);
    let specular = fresnel * d * vis;
    let diffuse = (vec3<f32>(1.0, 1.0, 1.0) - fresnel) * (1.0 - metallic) * base / PI;
    let lit = (diffuse + specular) * frame.light_colour.rgb * nl * shadow_factor(world, n);
    return lit + base * frame.ambient.rgb;
}

fn lit_fragment(in: Varyings) -> vec4<f32> {
    let tex = textureSample(base_texture, base_sampler, in.uv);
    var base = draw.base_colour * tex;
    base = vec4<f32>(mix(base.rgb, frame.tint_colour.rgb, draw.params.z), base.a);
    return vec4<f32>(shade(base.rgb, draw.params.x, draw.params.y, in.world, in.normal, in.view), base.a);
}
