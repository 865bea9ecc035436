#version 410 core
// pyrender's mesh.vert, with the wind's sway, sub-frame butterfly copies and normals by the cofactor matrix.
layout(location = 0) in vec3 position;
#ifdef NORMAL_LOC
layout(location = NORMAL_LOC) in vec3 normal;
#endif
#ifdef TEXCOORD_0_LOC
layout(location = TEXCOORD_0_LOC) in vec2 texcoord_0;
#endif
#ifdef COLOR_0_LOC
layout(location = COLOR_0_LOC) in vec4 color_0;
#endif
layout(location = INST_M_LOC) in mat4 inst_m;

uniform mat4 M;
uniform mat4 V;
uniform mat4 P;

#include "common.glsl"

out vec3 frag_position;
#ifdef NORMAL_LOC
out vec3 frag_normal;
#endif
#ifdef TEXCOORD_0_LOC
out vec2 uv_0;
#endif
#ifdef COLOR_0_LOC
out vec4 color_multiplier;
#endif
flat out int frag_copy;  // which sub-frame pose (butterflies), else -1 ...
flat out int frag_copies;  // ... of how many

void main()
{
    float tag = 1.0;
#ifdef COLOR_0_LOC
    tag = color_0.a;
    color_multiplier = color_0;
    if (!is_butterfly(tag)) {  // an instance's own colour factor minus 1 in its bottom row (grass tufts; else 0)
        color_multiplier.rgb *= vec3(1.0) + vec3(inst_m[0][3], inst_m[1][3], inst_m[2][3]);
    }
#endif
    int copy, copies;
    mat4 model = M * instance_pose(inst_m, tag, copy, copies);
    frag_copy = copy;
    frag_copies = copies;
    if (copy == -2) {
        gl_Position = NOWHERE;
        return;
    }
    vec3 p = sway((model * vec4(position, 1.0)).xyz, tag);
    frag_position = p;
    gl_Position = P * V * vec4(p, 1.0);
#ifdef NORMAL_LOC
    mat3 m = mat3(model);  // the cofactor matrix: the inverse transpose up to a positive factor
    mat3 cof = mat3(cross(m[1], m[2]), cross(m[2], m[0]), cross(m[0], m[1]));
    frag_normal = normalize(cof * normal);
#endif
#ifdef TEXCOORD_0_LOC
    uv_0 = texcoord_0;
#endif
}
