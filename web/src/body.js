// The shaded body's rules, read from web/src/body_style.json (which `llanim render` reads too, so
// the report's players and the videos show the same body): a joint's class from its BVH name, the
// segments drawn (capsules and head spheres, radii as fractions of the standing height), their
// colours, the standing height, and the camera placement. No drawing here: player.js draws what
// these functions describe, in WebGL or on a 2D canvas.
import * as THREE from 'three';
import style from './body_style.json';

export { style };

// A colour of the json (linear RGB in [0, 1]) as a three.js colour.
export function styleColor(rgb) {
  return new THREE.Color().setRGB(rgb[0], rgb[1], rgb[2], THREE.LinearSRGBColorSpace);
}

// The class of a joint: the first rule of `parts` whose text occurs in the lower-case name.
export function jointPart(name) {
  const n = name.toLowerCase();
  for (const [text, part] of style.parts) if (n.includes(text)) return part;
  return 'other';
}

export function partColor(part) {
  if (part === 'hand' || part === 'finger') return style.color.hands;
  if (part === 'head') return style.color.head;
  return style.color.body;
}

// The standing height: the Y extent of the joints in the rest pose. Call it on bones whose
// matrixWorld holds the rest pose (as BVHLoader builds them: position = offset, no rotation).
export function standingHeight(bones) {
  let lo = Infinity, hi = -Infinity;
  const p = new THREE.Vector3();
  for (const b of bones) {
    p.setFromMatrixPosition(b.matrixWorld);
    lo = Math.min(lo, p.y);
    hi = Math.max(hi, p.y);
  }
  return hi > lo ? hi - lo : 0;
}

// What is drawn of a skeleton, from its rest pose (bones as for standingHeight):
//   { kind: 'capsule', from, to, part, radius, color }  a segment joint -> child
//   { kind: 'sphere', from, to, part, radius, color }   a head: centred between from and to
//                                                      (to === from for a childless head joint)
// `from` and `to` are bones; radius is in the BVH's units.
export function bodySegments(bones, height) {
  const out = [];
  const a = new THREE.Vector3(), b = new THREE.Vector3();
  const isJoint = (x) => x && x.isBone;
  for (const child of bones) {
    const joint = child.parent;
    if (!isJoint(joint)) continue;
    const part = jointPart(joint.name);
    if (part === 'hidden' || jointPart(child.name) === 'hidden') continue;   // no segment to a hidden joint either
    a.setFromMatrixPosition(joint.matrixWorld);
    b.setFromMatrixPosition(child.matrixWorld);
    if (a.distanceTo(b) < 1e-6 * height) continue;
    const radius = style.radius[part === 'head' ? 'head' : part] * height;
    out.push({ kind: part === 'head' ? 'sphere' : 'capsule', from: joint, to: child, part, radius, color: partColor(part) });
  }
  for (const joint of bones) {
    if (jointPart(joint.name) !== 'head' || joint.children.some(isJoint)) continue;
    // An end site below a head segment adds no sphere of its own (parts_about).
    if (isJoint(joint.parent) && jointPart(joint.parent.name) === 'head') continue;
    out.push({ kind: 'sphere', from: joint, to: joint, part: 'head', radius: style.radius.head * height, color: style.color.head });
  }
  return out;
}

// The camera of camera_about for `box` (the joints' bounds over the clip; views side by side
// share one) and a canvas of `aspect` = width / height: { position, target, fov, distance }.
export function cameraPlacement(box, aspect) {
  const cam = style.camera;
  const target = box.getCenter(new THREE.Vector3()), size = box.getSize(new THREE.Vector3());
  const extent = cam.margin * Math.max(size.y, size.x / aspect);
  const distance = extent / 2 / Math.tan(THREE.MathUtils.degToRad(cam.fov_deg) / 2);
  const az = THREE.MathUtils.degToRad(cam.azimuth_deg), el = THREE.MathUtils.degToRad(cam.elevation_deg);
  const position = new THREE.Vector3(Math.sin(az) * Math.cos(el), Math.sin(el), Math.cos(az) * Math.cos(el))
                     .multiplyScalar(distance).add(target);
  return { position, target, fov: cam.fov_deg, distance };
}

// The direction the light travels (unit).
export function lightDirection() {
  return new THREE.Vector3(...style.light.direction).normalize();
}

// sRGB encoding of a linear value (what the canvas finally shows).
function srgb(x) {
  return x <= 0.0031308 ? 12.92 * x : 1.055 * Math.pow(x, 1 / 2.4) - 0.055;
}

// The opacity of a black layer that, blended over the floor after sRGB encoding (as WebGL blends
// into the canvas), leaves color.shadow of the floor's linear shade.
export function shadowOpacity() {
  const f = style.color.floor_light[1];
  return 1 - srgb(style.color.shadow * f) / srgb(f);
}
