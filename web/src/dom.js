// h(tag, props, ...children): a DOM element with properties and children, for the pages' views.
export function h(tag, props = {}, ...children) {
  const el = document.createElement(tag);
  Object.assign(el, props);
  el.append(...children);
  return el;
}
