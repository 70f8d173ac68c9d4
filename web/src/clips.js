// Clip data files: each clips/<name>.js calls LlanimWeb.registerClip(name, {bvh: {system: text},
// words: [[start, end, text], ...]}). They are classic scripts added on demand, so the pages work
// when opened from disk (file:// forbids fetch and module scripts).
const loaded = new Map();
const waiting = new Map();

export function registerClip(name, payload) {
  loaded.set(name, payload);
  const w = waiting.get(name);
  if (w) {
    waiting.delete(name);
    w.resolve(payload);
  }
}

export function loadClip(name, src) {
  if (loaded.has(name)) return Promise.resolve(loaded.get(name));
  return new Promise((resolve, reject) => {
    waiting.set(name, { resolve, reject });
    const s = document.createElement('script');
    s.src = src;
    s.onerror = () => {
      waiting.delete(name);
      reject(new Error(`cannot load ${src}`));
    };
    document.head.append(s);
  });
}
