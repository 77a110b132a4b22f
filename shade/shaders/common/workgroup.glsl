// Workgroup-id remapping (host side: ooc::shade::MakeWorkgroupGrid).
// lavapipe gives each CPU thread a contiguous range of workgroups; multiplying the linear id by
// a number coprime to the group count permutes the groups so that every thread's range covers
// the whole problem and costly regions are shared between the cores. The host keeps
// group_count * multiplier < 2^32, so the 32-bit product never wraps.
#ifndef OOC_SHADE_WORKGROUP_GLSL
#define OOC_SHADE_WORKGROUP_GLSL

uint RemappedWorkgroup(uint group_count, uint multiplier) {
  uint linear = gl_WorkGroupID.x + gl_WorkGroupID.y * gl_NumWorkGroups.x;
  if (group_count <= 1u || multiplier <= 1u) return linear;
  return (linear * multiplier) % group_count;
}

#endif  // OOC_SHADE_WORKGROUP_GLSL
