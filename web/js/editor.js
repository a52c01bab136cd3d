// The editor's state: the scene being edited (scene JSON), the attribute locks of each
// object, the selection, and undo/redo as a stack of snapshots.

export const ATTRIBUTES = ["class", "position", "size", "yaw"];

const clone = (x) => JSON.parse(JSON.stringify(x));

export class Editor {
  constructor(onChange) {
    this.scene = null;       // scene JSON
    this.locks = [];         // per object: {class, position, size, yaw} booleans
    this.selected = -1;
    this.scores = null;      // outliers answer (objects ranked lowest first) or null
    this.undoStack = [];
    this.redoStack = [];
    this.onChange = onChange;
  }

  snapshot() { return { scene: clone(this.scene), locks: clone(this.locks), selected: this.selected }; }
  restore(s) {
    this.scene = s.scene; this.locks = s.locks; this.selected = s.selected; this.scores = null;
    this.onChange();
  }

  // Replaces the scene (a new variant): history starts again.
  load(scene) {
    this.scene = clone(scene);
    this.locks = scene.objects.map(() => ({ class: false, position: false, size: false, yaw: false }));
    this.selected = -1;
    this.scores = null;
    this.undoStack = [];
    this.redoStack = [];
    this.onChange();
  }

  // Records the current state before a change (call, then mutate, then changed()).
  record() {
    if (!this.scene) return;
    this.undoStack.push(this.snapshot());
    if (this.undoStack.length > 200) this.undoStack.shift();
    this.redoStack = [];
  }
  changed() { this.scores = null; this.onChange(); }

  // A new scene from the model, same objects first (locks kept) and new ones unlocked.
  apply(scene) {
    this.record();
    const locks = scene.objects.map((_, i) => this.locks[i] || { class: false, position: false, size: false, yaw: false });
    this.scene = clone(scene);
    this.locks = locks;
    if (this.selected >= scene.objects.length) this.selected = -1;
    this.changed();
  }

  undo() {
    if (!this.undoStack.length) return;
    this.redoStack.push(this.snapshot());
    this.restore(this.undoStack.pop());
  }
  redo() {
    if (!this.redoStack.length) return;
    this.undoStack.push(this.snapshot());
    this.restore(this.redoStack.pop());
  }

  select(i) { this.selected = i; this.onChange(); }
  object() { return this.selected >= 0 ? this.scene.objects[this.selected] : null; }
  lockedOf(i) { return ATTRIBUTES.filter((a) => this.locks[i][a]); }
  unlockedOf(i) { return ATTRIBUTES.filter((a) => !this.locks[i][a]); }

  remove(i) {
    this.record();
    this.scene.objects.splice(i, 1);
    this.locks.splice(i, 1);
    this.selected = -1;
    this.changed();
  }
}
