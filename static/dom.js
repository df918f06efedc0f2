// @ts-check
// The one DOM helper the browser modules share: build an element with attributes and children.

/**
 * @typedef {Record<string, unknown> & { className?: string, dataset?: Record<string, string> }} Attrs
 * @typedef {Node | string | number | null | undefined | false} Child
 */

/**
 * Return a new element: `className`, `dataset`, `on<event>` listeners and other attributes
 * (true sets an empty attribute; null, undefined and false are left out), then the children.
 * @template {keyof HTMLElementTagNameMap} K
 * @param {K} tag
 * @param {Attrs} [attrs]
 * @param {...(Child | Child[])} children
 * @returns {HTMLElementTagNameMap[K]}
 */
export function h(tag, attrs = {}, ...children) {
  const node = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (v == null || v === false) continue;
    if (k === "className") node.className = String(v);
    else if (k === "dataset") Object.assign(node.dataset, v);
    else if (k.startsWith("on") && typeof v === "function")
      node.addEventListener(k.slice(2), /** @type {EventListener} */ (v));
    else if (v === true) node.setAttribute(k, "");
    else node.setAttribute(k, String(v));
  }
  for (const c of children.flat()) {
    if (c == null || c === false) continue;
    node.append(typeof c === "number" ? String(c) : c);
  }
  return node;
}

/**
 * Return a button that does not take the keyboard focus, so the tool's keys keep working after a click.
 * @param {Child | Child[]} label
 * @param {Attrs} [attrs]
 * @returns {HTMLButtonElement}
 */
export function button(label, attrs = {}) {
  const b = h("button", { type: "button", ...attrs }, label);
  b.addEventListener("mousedown", (e) => e.preventDefault());
  return b;
}
