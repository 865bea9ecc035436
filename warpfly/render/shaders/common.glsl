// Shared by warpfly's vertex shaders (expanded where a shader says `#include "common.glsl"`).
//
// A vertex's tag is its colour's alpha: 1 (255) a rigid vertex; 0.5 <= tag < 1 a plant vertex that sways in the
// wind with weight 2 (1 - tag); tag < 0.25 a butterfly part, whose instances come in groups of n consecutive
// sub-frame poses over the shutter (kernels/poses.py writes them; copy n / 2 is the one at the shutter's centre):
// n is the tag in 255ths (warpfly/render/instances.py sets it per level), u_copies where it is 0;
// 0.25 <= tag < 0.5 a rigid vertex of a thin surface that lets light through (the merged far level's wings).

uniform float u_time;    // simulated time [s]
uniform vec4 u_wind;     // xy: the wind's direction (unit), z: sway at 1 m height [cm], w: gust frequency [Hz]
uniform int u_copies;    // sub-frame poses per butterfly where its tag does not say (1: no motion blur)

const float TAG_BUTTERFLY = 0.25;
const float TAG_PLANT = 0.5;

bool is_butterfly(float tag) { return tag < TAG_BUTTERFLY; }

// Sub-frame poses per instance of a butterfly part.
int copies_of(float tag)
{
    int n = int(tag * 255.0 + 0.5);
    return n > 0 ? n : u_copies;
}

// An instance's transform, and for a butterfly part which of its sub-frame poses it is (copy; -1: not a
// butterfly; -2: a pose this butterfly does not use) of how many (copies). Where a butterfly's wings sweep few
// pixels kernels/poses.py gives it fewer poses than its batch's rows: their count in the bottom row of each
// matrix (0 in an affine transform; put back here).
mat4 instance_pose(mat4 m, float tag, out int copy, out int copies)
{
    copy = -1;
    copies = 1;
    if (!is_butterfly(tag)) {
        m[0][3] = 0.0;  // (a grass tuft's colour factor: mesh.vert reads it)
        m[1][3] = 0.0;
        m[2][3] = 0.0;
        return m;
    }
    copies = copies_of(tag);
    copy = gl_InstanceID % copies;
    int used = int(m[0][3] + 0.5);
    m[0][3] = 0.0;
    if (used > 0) {
        copies = used;
        copy = copy < used ? copy : -2;
    }
    return m;
}

// Plants lean with the wind: a shear along the wind that grows with the height above the ground, in gusts that
// travel with the wind (a function of the world position, so a flower's stem, leaves and head move together).
vec3 sway(vec3 p, float tag)
{
    if (tag >= 0.999 || tag < TAG_PLANT) {
        return p;
    }
    float weight = 2.0 * (1.0 - tag);
    float phase = dot(p.xy, u_wind.xy) * 0.006 - 6.2831853 * u_wind.w * u_time;
    float gust = 0.65 + 0.35 * sin(phase) + 0.15 * sin(2.7 * phase + 0.013 * (p.x - p.y));
    vec2 side = vec2(-u_wind.y, u_wind.x) * 0.25 * sin(1.9 * phase + 0.011 * (p.x + p.y));
    float lean = u_wind.z * weight * max(p.z, 0.0) * 0.01;
    p.xy += (u_wind.xy * gust + side) * lean;
    return p;
}

// Vertices a pass must not draw go outside the clip volume (every triangle made of them is clipped away).
const vec4 NOWHERE = vec4(2.0, 2.0, 2.0, 1.0);
