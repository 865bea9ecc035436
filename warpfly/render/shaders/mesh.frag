#version 410 core
// warpfly's surfaces, in place of pyrender's mesh.frag: Lambert sun light with soft shadows (four taps of the
// shadow map in a cross turned per pixel, each a hardware-filtered 2x2 compare), sky and ground light, distance haze towards the sky's colour, the
// sky dome's gradient and sun glow, the ground's procedural grass and ambient occlusion, alpha-tested wing textures, and the motion
// blur of butterflies: each of its sub-frame poses writes its own share of the pixel's samples.
// kernels/splat.py lights the splatted far level the same way (warpfly/render/look.py holds the constants).

struct DirectionalLight {
    vec3 color;
    float intensity;
    vec3 direction;
#ifdef DIRECTIONAL_LIGHT_SHADOWS
    sampler2DShadow shadow_map;
    mat4 light_matrix;
#endif
};

struct Material {
    vec3 emissive_factor;
    vec4 base_color_factor;
    float metallic_factor;  // warpfly: which surface (KIND_*, in tenths)
    float roughness_factor;
#ifdef HAS_BASE_COLOR_TEX
    sampler2D base_color_texture;
#endif
#ifdef HAS_OCCLUSION_TEX
    sampler2D occlusion_texture;  // warpfly: the ground's ambient occlusion (warpfly/render/occlusion.py)
#endif
};

uniform Material material;
uniform DirectionalLight directional_lights[MAX_DIRECTIONAL_LIGHTS];
uniform int n_directional_lights;
uniform vec3 cam_pos;

uniform vec3 u_sun_dir;      // towards the sun (unit)
uniform vec3 u_sky_zenith;   // linear RGB
uniform vec3 u_sky_horizon;
uniform vec3 u_sky_light;    // light from the sky above (linear RGB) ...
uniform vec3 u_ground_light; // ... and bounced from the ground below
uniform vec4 u_glow;         // sun glow: strength, power; sun disc: strength, cosine of its radius
uniform vec4 u_haze;         // 1 / haze distance [1/cm], distance where the haze is complete [cm]
uniform vec4 u_shadow;       // filter radius [shadow-map uv], normal offset [cm], depth bias
uniform vec4 u_ground;       // grass: frequencies [1/cm] of blades, clumps, patches; blade contrast
uniform vec3 u_ground_lush;  // linear RGB
uniform vec3 u_ground_dry;
uniform int u_samples;       // multisample samples per pixel (0: off)
uniform int u_frame;         // frame counter (the blur's per-pixel choice of poses changes every frame)
uniform float u_exposure;
uniform float u_translucency;  // the share of the light on a wing's other side that comes through it
uniform vec4 u_clouds;        // the share of the sky clouds cover, their layer's scale, drift [tiles/s]
uniform vec4 u_ao;            // the ground's occlusion texture: its corner (x, y) [cm], 1 / its size [1/cm]
uniform float u_time;
uniform vec4 u_wind;

in vec3 frag_position;
#ifdef NORMAL_LOC
in vec3 frag_normal;
#endif
#ifdef TEXCOORD_0_LOC
in vec2 uv_0;
#endif
#ifdef COLOR_0_LOC
in vec4 color_multiplier;
#endif
flat in int frag_copy;
flat in int frag_copies;

out vec4 frag_color;

const int KIND_LIT = 0;
const int KIND_GROUND = 1;
const int KIND_SKY = 2;
const int KIND_WING = 3;


uint hash(uvec3 v)
{
    v = v * 1664525u + 1013904223u;
    v.x += v.y * v.z; v.y += v.z * v.x; v.z += v.x * v.y;
    v ^= v >> 16u;
    v.x += v.y * v.z; v.y += v.z * v.x; v.z += v.x * v.y;
    return v.x ^ v.y ^ v.z;
}

vec3 to_linear(vec3 c) { return pow(c, vec3(2.2)); }

// linear light -> the frame's colour: a soft shoulder instead of clipping (exposure u_exposure), gamma 2.2
vec3 encode(vec3 c) { return pow(vec3(1.0) - exp(-u_exposure * max(c, vec3(0.0))), vec3(1.0 / 2.2)); }

vec3 sky(vec3 d)
{
    float up = clamp(d.z, 0.0, 1.0);
    vec3 c = mix(u_sky_horizon, u_sky_zenith, sqrt(up));
    float cs = max(dot(d, u_sun_dir), 0.0);
    vec3 sun = directional_lights[0].color * directional_lights[0].intensity;
    return c + sun * (u_glow.x * pow(cs, u_glow.y) + 0.25 * u_glow.x * cs * cs * cs * cs);
}

vec3 hazed(vec3 c, float dist, vec3 d)
{
    float f = 1.0 - exp(-dist * u_haze.x);
    f = max(f, smoothstep(0.6 * u_haze.y, u_haze.y, dist));
    return mix(c, sky(vec3(d.xy, max(d.z, 0.0))), f);
}

#ifdef HAS_BASE_COLOR_TEX
// Clouds over the sky's colour c in direction d: a layer high above (the texture's noise fields in the plane
// d.xy / d.z) drifting with the wind, lit by the sky and the sun, darker where thick, faded towards the horizon.
vec3 clouds(vec3 c, vec3 d)
{
    if (d.z <= 0.0 || u_clouds.x <= 0.0) {
        return c;
    }
    vec2 uv = d.xy / (d.z + 0.12) * u_clouds.y + u_wind.xy * (u_time * u_clouds.z);
    vec4 big = texture(material.base_color_texture, uv);
    vec4 fine = texture(material.base_color_texture, uv * 3.3 + vec2(0.21, 0.57));
    float density = 0.75 * big.r + 0.25 * fine.g + 0.5 * (big.b - 0.5);
    float edge = 1.0 - u_clouds.x;
    float cover = smoothstep(edge - 0.06, edge + 0.1, density) * smoothstep(0.0, 0.08, d.z);
    float thick = smoothstep(edge, edge + 0.35, density);
    vec3 sun = directional_lights[0].color * directional_lights[0].intensity;
    vec3 lit = (u_sky_light + 0.55 * sun) * mix(1.0, 0.62, thick) * (0.9 + 0.2 * fine.g);
    return mix(c, lit, cover * 0.95);
}
#endif

float sun_visible(vec3 n)
{
#ifdef DIRECTIONAL_LIGHT_SHADOWS
    vec4 q = directional_lights[0].light_matrix * vec4(frag_position + n * u_shadow.y, 1.0);
    vec3 c = q.xyz / q.w * 0.5 + 0.5;
    float a = 6.2831853 * fract(52.9829189 * fract(dot(gl_FragCoord.xy, vec2(0.06711056, 0.00583715))));
    vec2 r1 = vec2(cos(a), sin(a)) * u_shadow.x;
    vec2 r2 = vec2(-r1.y, r1.x);
    float z = c.z - u_shadow.z;
    float lit = textureLod(directional_lights[0].shadow_map, vec3(c.xy + 0.5 * r1, z), 0.0)
              + textureLod(directional_lights[0].shadow_map, vec3(c.xy - 0.5 * r1, z), 0.0)
              + textureLod(directional_lights[0].shadow_map, vec3(c.xy + r2, z), 0.0)
              + textureLod(directional_lights[0].shadow_map, vec3(c.xy - r2, z), 0.0);
    float outside = step(1.0, max(max(abs(c.x - 0.5), abs(c.y - 0.5)) * 2.0, c.z));
    return max(0.25 * lit, outside);
#else
    return 1.0;
#endif
}

// Motion blur: sample s of the pixel shows one of the copies / samples sub-frame poses of its stratum, by a
// dither over the pixels (shifted every frame); with fewer poses than samples every pose writes samples / copies
// of them. Without multisampling a pixel shows one of the poses.
void blur_mask()
{
    gl_SampleMask[0] = -1;  // (a shader that writes the mask must write it on every path)
    int copies = frag_copies;
    if (frag_copy < 0 || copies <= 1) {
        return;
    }
    int samples = max(u_samples, 1);
    if (copies <= samples) {
        int mask = 0;
        for (int s = frag_copy; s < samples; s += copies) {
            mask |= 1 << s;
        }
        gl_SampleMask[0] = mask;
        return;
    }
    int per = copies / samples;
    int stratum = frag_copy / per;
    // interleaved gradient noise, moved every frame and turned per stratum: neighbouring pixels show other poses
    // (without the grid an ordered dither shows on a fan of poses)
    vec2 px = floor(gl_FragCoord.xy) + vec2(5.0, 11.0) * float(u_frame % 64);
    float noise = fract(52.9829189 * fract(dot(px, vec2(0.06711056, 0.00583715))) + 0.618034 * float(stratum));
    if (frag_copy % per != min(int(noise * float(per)), per - 1)) {
        discard;
    }
    if (samples > 1) {
        gl_SampleMask[0] = 1 << stratum;
    }
}

void main()
{
    int kind = int(material.metallic_factor * 10.0 + 0.5);
    vec3 to_eye = cam_pos - frag_position;
    float dist = length(to_eye);
    vec3 d = -to_eye / max(dist, 1e-6);
    blur_mask();  // (first: gl_SampleMask is written on every path, the sky's too, or its samples are undefined)
    if (kind == KIND_SKY) {
        vec3 c = sky(d);
        float cs = dot(d, u_sun_dir);
        c += directional_lights[0].color * u_glow.z * smoothstep(u_glow.w, mix(u_glow.w, 1.0, 0.4), cs);
#ifdef HAS_BASE_COLOR_TEX
        c = clouds(c, d);
#endif
        frag_color = vec4(encode(c), 1.0);
        return;
    }
    vec3 albedo = vec3(0.8);
    float alpha = 1.0;
    float open_sky = 1.0;  // the light around that reaches the surface (ambient occlusion)
#ifdef COLOR_0_LOC
    albedo = to_linear(color_multiplier.rgb);
#endif
#ifdef HAS_BASE_COLOR_TEX
    if (kind == KIND_GROUND) {
        vec2 xy = frag_position.xy;
        vec4 fine = texture(material.base_color_texture, xy * u_ground.x);
        vec4 coarse = texture(material.base_color_texture, xy * u_ground.z + vec2(0.37, 0.71));
        float patches = smoothstep(0.25, 0.75, coarse.b * 0.7 + fine.b * 0.3);
        albedo = mix(u_ground_lush, u_ground_dry, patches * 0.8);
        albedo *= 1.0 + u_ground.w * (fine.r - 0.5) + 0.35 * (coarse.g - 0.5);
#ifdef HAS_OCCLUSION_TEX
        open_sky = texture(material.occlusion_texture, (xy - u_ao.xy) * u_ao.zw).r;
#endif
    } else {
        vec4 t = texture(material.base_color_texture, uv_0);
        if (t.a < 0.08) {
            discard;
        }
        alpha = clamp((t.a - 0.5) / max(fwidth(t.a), 1e-3) + 0.5, 0.0, 1.0);
        albedo = t.rgb;  // (wing textures hold linear values: their mipmaps average light, not encoded colours)
    }
#endif
    vec3 n = vec3(0.0, 0.0, 1.0);
#ifdef NORMAL_LOC
    n = normalize(frag_normal);
#endif
    vec3 l = -normalize(directional_lights[0].direction);
    vec3 sun = directional_lights[0].color * directional_lights[0].intensity;
    float nl = dot(n, l);
    vec3 light = mix(u_ground_light, u_sky_light, 0.5 + 0.5 * n.z) * open_sky;
    float facing = max(nl, 0.0);
    bool thin = kind == KIND_WING;
#ifdef COLOR_0_LOC
    thin = thin || (color_multiplier.a >= 0.25 && color_multiplier.a < 0.5);  // (tags: shaders/common.glsl)
#endif
    if (thin) {  // thin wings let some of the light on their other side through
        light += u_translucency * mix(u_ground_light, u_sky_light, 0.5 - 0.5 * n.z);
        facing += u_translucency * max(-nl, 0.0);
    }
    light += sun * (facing * sun_visible(nl > 0.0 ? n : -n) * (0.5 + 0.5 * open_sky));  // (contact shadows)
    vec3 c = hazed(albedo * light, dist, d);
    frag_color = vec4(encode(c), alpha);
}
