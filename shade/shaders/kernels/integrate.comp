// Diffuse-only variant; see integrate_kernel.glsl.
#version 460
#extension GL_GOOGLE_include_directive : require
#include "integrate_kernel.glsl"
