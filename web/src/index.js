// The bundle's entry: window.LlanimWeb.{initReport, initStudy, registerClip, countBvhJoints}.
export { initReport } from './report.js';
export { initStudy } from './study.js';
export { registerClip } from './clips.js';
export { countBvhJoints } from './player.js';
