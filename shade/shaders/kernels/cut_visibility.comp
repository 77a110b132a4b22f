// Diffuse-only variant; see cut_visibility_kernel.glsl.
#version 460
#extension GL_GOOGLE_include_directive : require
#include "cut_visibility_kernel.glsl"
