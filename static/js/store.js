// The page's state, in one place. Views subscribe to the keys they depend on and are called only when one
// of them changed; every change goes through set() (usually inside an action, see actions.js).
//
// Changes are batched: set() records which keys changed and the subscribers run once, in a microtask, with
// the union of the keys changed since the last run (so an action that sets five keys redraws each panel
// once). A subscriber may return a promise (plotly's Plotly.react does): idle() resolves when every
// subscriber run so far has settled, which is when the page is drawn for the current state.

/** Equal for the store's purposes: the same value, or arrays of the same primitives (say `accrued`). */
function same(a, b) {
  if (Object.is(a, b)) return true;
  if (!Array.isArray(a) || !Array.isArray(b) || a.length !== b.length) return false;
  return a.every((x, k) => Object.is(x, b[k]) && (x === null || typeof x !== "object"));
}

export function createStore(initial = {}) {
  let state = Object.freeze({ ...initial });
  const subscribers = [];
  let changed = new Set();
  let scheduled = false;
  let revision = 0;
  const running = new Set(); // promises returned by subscribers, not settled yet
  let idleWaiters = [];

  function settleIdle() {
    if (scheduled || running.size) return;
    const waiters = idleWaiters;
    idleWaiters = [];
    for (const resolve of waiters) resolve(revision);
  }

  function flush() {
    scheduled = false;
    const keys = changed;
    changed = new Set();
    revision += 1;
    const rev = revision;
    for (const sub of [...subscribers]) {
      if (!sub.keys.some((k) => keys.has(k))) continue;
      let result;
      try {
        result = sub.fn(state, keys, rev);
      } catch (error) {
        // One broken view must not keep the others from drawing; the error still reaches the console.
        queueMicrotask(() => {
          throw error;
        });
        continue;
      }
      if (result && typeof result.then === "function") {
        const p = Promise.resolve(result).catch((error) => queueMicrotask(() => {
          throw error;
        }));
        running.add(p);
        p.finally(() => {
          running.delete(p);
          settleIdle();
        });
      }
    }
    settleIdle();
  }

  return {
    /** The whole (frozen) state, or one key of it. */
    get(key) {
      return key === undefined ? state : state[key];
    },

    /** Change some keys; subscribers of the changed ones run once, soon (a microtask). */
    set(patch) {
      let next = null;
      for (const [key, value] of Object.entries(patch)) {
        if (same(state[key], value)) continue;
        next ??= { ...state };
        next[key] = value;
        changed.add(key);
      }
      if (!next) return;
      state = Object.freeze(next);
      if (!scheduled) {
        scheduled = true;
        queueMicrotask(flush);
      }
    },

    /** Call fn(state, changedKeys, revision) whenever one of `keys` changed. Returns a function that unsubscribes. */
    subscribe(keys, fn) {
      const sub = { keys: [...keys], fn };
      subscribers.push(sub);
      return () => {
        const k = subscribers.indexOf(sub);
        if (k >= 0) subscribers.splice(k, 1);
      };
    },

    /** Resolves (with the revision drawn) once no change is waiting and every subscriber's drawing settled. */
    idle() {
      return new Promise((resolve) => {
        idleWaiters.push(resolve);
        settleIdle();
      });
    },

    /** How many batches of changes have been handed to subscribers so far. */
    get revision() {
      return revision;
    },
  };
}
