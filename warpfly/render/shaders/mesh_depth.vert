#version 410 core
// The shadow map's pass (pyrender's mesh_depth.vert): plants sway as they do in the frame, and a butterfly
// casts the shadow of its shutter-centre pose only.
layout(location = 0) in vec3 position;
#ifdef COLOR_0_LOC
layout(location = COLOR_0_LOC) in vec4 color_0;
#endif
layout(location = INST_M_LOC) in mat4 inst_m;

uniform mat4 P;
uniform mat4 V;
uniform mat4 M;

#include "common.glsl"

void main()
{
    float tag = 1.0;
#ifdef COLOR_0_LOC
    tag = color_0.a;
#endif
    int copy, copies;
    mat4 m = instance_pose(inst_m, tag, copy, copies);
    if (copy != -1 && copy != copies / 2) {  // a butterfly: its shutter-centre pose only
        gl_Position = NOWHERE;
        return;
    }
    vec3 p = sway((M * m * vec4(position, 1.0)).xyz, tag);
    gl_Position = P * V * vec4(p, 1.0);
}
