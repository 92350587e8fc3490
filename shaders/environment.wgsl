// The environment (render::environment): the room seen from inside, the table top and its
// legs. params.z picks the surface: 0 room, 1 wood (table top), 2 metal (legs).
//
// The room is cheap on purpose (it covers most pixels of a headset frame): Lambert from the
// key light at half strength plus a sky/floor ambient, no shadow lookup, no specular. Its
// floor is tiled in 0.5 m tiles and its walls carry a 10 cm skirting board: known sizes
// that give the eye the scale of the grasp. Lines are filtered by their screen-space width
// (fwidth), so they do not shimmer when far away.

// The vertex stage is the scene's (the same outputs: lavapipe's multiview kept a second
// varying layout from reaching the right eye). The mesh's own coordinates in metres are
// recovered per fragment from the world position and the draw's model matrix.
@vertex
fn vs_main(
    @builtin(view_index) view: u32,
    @location(0) position: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) uv: vec2<f32>,
) -> Varyings {
    return rigid_varyings(view, position, normal, uv);
}

// `world` in the draw's model frame, metres (the model is a rotation times a diagonal scale
// times a translation: the room's stage placement, the table parts' boxes).
fn model_local(world: vec3<f32>) -> vec3<f32> {
    let d = world - draw.model[3].xyz;
    return vec3<f32>(
        dot(d, normalize(draw.model[0].xyz)),
        dot(d, normalize(draw.model[1].xyz)),
        dot(d, normalize(draw.model[2].xyz)),
    );
}

// 1 on a line of half width `w` at every multiple of `period`; `aa` is the coordinate's
// screen-space derivative (taken in uniform control flow by the caller).
fn grid_line(x: f32, aa: f32, period: f32, w: f32) -> f32 {
    let d = abs(fract(x / period + 0.5) - 0.5) * period;
    return 1.0 - smoothstep(w, w + max(aa, 1e-5), d);
}

// The room's colour at `local` (stage metres) on a surface whose normal's stage-up part is
// `n_up`; `aa` holds fwidth of local x, y, z.
fn room_colour(local: vec3<f32>, aa: vec3<f32>, n_up: f32) -> vec3<f32> {
    // Floor: 0.5 m tiles, alternate tiles a shade apart, 4 mm grout.
    let cell = floor(local.xz / 0.5);
    let checker = f32((i32(cell.x) + i32(cell.y)) & 1);
    let tile = vec3<f32>(0.50, 0.47, 0.43) * (1.0 - 0.08 * checker);
    let grout = max(grid_line(local.x, aa.x, 0.5, 0.004), grid_line(local.z, aa.z, 0.5, 0.004));
    let floor_c = mix(tile, vec3<f32>(0.30, 0.29, 0.27), grout);
    // Walls: warm off-white, a dark skirting board at the bottom 10 cm.
    let skirting = 1.0 - smoothstep(0.10, 0.10 + max(aa.y, 1e-5), local.y);
    let wall = mix(vec3<f32>(0.66, 0.64, 0.60), vec3<f32>(0.26, 0.24, 0.22), skirting);
    let ceiling = vec3<f32>(0.78, 0.78, 0.76);
    return select(select(wall, ceiling, n_up < -0.5), floor_c, n_up > 0.5);
}

@fragment
fn fs_main(in: Varyings) -> @location(0) vec4<f32> {
    let local = model_local(in.world);
    let aa = fwidth(local);
    let aw = fwidth(in.world);
    let kind = u32(draw.params.z + 0.5);
    let n = normalize(in.normal);
    if kind == 0u {
        // The room: its mesh normals face in; n_up in the stage frame is the mesh's own y.
        let up = normalize(draw.model[1].xyz);
        let n_up = dot(n, up);
        let base = room_colour(local, aa, n_up) * draw.base_colour.rgb;
        let l = frame.light_dir.xyz;
        let key = max(dot(n, l), 0.0) * 0.5;
        // Sky from above, the floor's bounce from below.
        let sky = mix(vec3<f32>(0.30, 0.29, 0.27), vec3<f32>(0.55, 0.56, 0.58), 0.5 + 0.5 * dot(n, up));
        let lit = base * (frame.light_colour.rgb * key / PI + sky);
        return vec4<f32>(lit, 1.0);
    }
    var base = draw.base_colour.rgb;
    if kind == 1u {
        // Oak planks 16 cm wide along the table's width, each a shade of its own, 1 mm
        // seams, and a faint grain that fades out before it would alias.
        let plank = floor(in.world.z / 0.16);
        let shade_of = fract(sin(plank * 12.9898) * 43758.547);
        let seam = grid_line(in.world.z, aw.z, 0.16, 0.0006);
        let grain_fade = 1.0 - smoothstep(0.0008, 0.003, aw.z);
        let grain = sin(in.world.z * 700.0 + 2.5 * sin(in.world.x * 6.0 + plank * 1.7)) * grain_fade;
        base = base * (0.90 + 0.14 * shade_of + 0.035 * grain) * (1.0 - 0.45 * seam);
    }
    return vec4<f32>(shade(base, draw.params.x, draw.params.y, in.world, n, in.view), 1.0);
}
