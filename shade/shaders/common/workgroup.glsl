// Workgroup-id remapping (host side: ooc::shade::MakeWorkgroupGrid).
// lavapipe gives each CPU thread a contiguous range of workgroups; multiplying the linear id by
// a number coprime to the group count permutes the groups so that every thread's range covers
// the whole problem and costly regions are shared between the cores. The host keeps
// group_count * multiplier < 2^32, so the 32-bit product never wraps.
#ifndef OOC_SHADE_WORKGROUP_GLSL
#define OOC_SHADE_WORKGROUP_GLSL

// `offset`: where this dispatch's workgroups start in the grid, for a grid run as several
// dispatches (slices).
uint RemappedWorkgroup(uint group_count, uint multiplier, uint offset) {
  uint linear = gl_WorkGroupID.x + gl_WorkGroupID.y * gl_NumWorkGroups.x + offset;
  if (group_count <= 1u || multiplier <= 1u) return linear;
  return (linear * multiplier) % group_count;
}
uint RemappedWorkgroup(uint group_count, uint multiplier) { return RemappedWorkgroup(group_count, multiplier, 0u); }

#endif  // OOC_SHADE_WORKGROUP_GLSL
