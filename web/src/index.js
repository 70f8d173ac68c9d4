// The bundle's entry: window.LlanimWeb.{initReport, initStudy, registerClip, countBvhJoints,
// jointPart} (jointPart, the body's class of a BVH joint name, for the browser test).
export { initReport } from './report.js';
export { initStudy } from './study.js';
export { registerClip } from './clips.js';
export { countBvhJoints } from './player.js';
export { jointPart } from './body.js';
