// The message bar (#messages): the store's `messages`, each with a button that dismisses it.
import { $ } from "./dom.js";

export function mountMessages(store, actions) {
  const box = $("messages");
  const nodes = new Map(); // message id -> element, so that a message shown stays the same node

  store.subscribe(["messages"], ({ messages }, _changed, rev) => {
    const ids = new Set(messages.map((m) => m.id));
    for (const [id, node] of nodes) {
      if (!ids.has(id)) {
        node.remove();
        nodes.delete(id);
      }
    }
    for (const m of messages) {
      if (nodes.has(m.id)) continue;
      const div = document.createElement("div");
      div.className = `message ${m.kind}`;
      div.dataset.text = m.text;
      if (m.key) div.dataset.key = m.key;
      const span = document.createElement("span");
      span.textContent = m.text;
      const close = document.createElement("button");
      close.type = "button";
      close.textContent = "×";
      close.setAttribute("aria-label", "dismiss");
      close.addEventListener("click", () => actions.dismiss(m.id));
      div.append(span, close);
      box.append(div);
      nodes.set(m.id, div);
    }
    box.dataset.rendered = String(rev);
  });
}
