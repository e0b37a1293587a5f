// Boots @foxglove/studio-base's App the way packages/studio-web does, with an in-memory layout
// storage that holds the shipped layout as if it had been imported through "Import layout"
// (which stores the file's parsed JSON as the layout's data, unchanged).
(async function boot() {
  const S = window; // the UMD bundle puts its exports on the global object
  window.__boot = { stage: "start" };
  try {
    await S.initI18n();
    const layoutData = await (await fetch("/layout.json", { cache: "no-store" })).json();
    const id = "cycle-runner";
    const now = new Date().toISOString();
    const layouts = new Map();   // "namespace/id" -> Layout
    layouts.set(`local/${id}`, {
      id, name: "cycle-runner", permission: "CREATOR_WRITE",
      baseline: { data: layoutData, savedAt: now }, working: undefined, syncInfo: undefined,
    });
    const layoutStorage = {
      async list(ns) {
        return [...layouts.entries()].filter(([k]) => k.startsWith(ns + "/")).map(([, l]) => S.migrateLayout(l));
      },
      async get(ns, lid) { const l = layouts.get(`${ns}/${lid}`); return l && S.migrateLayout(l); },
      async put(ns, l) { layouts.set(`${ns}/${l.id}`, l); return l; },
      async delete(ns, lid) { layouts.delete(`${ns}/${lid}`); },
      async importLayouts() {},
    };
    const config = new Map([["telemetry.telemetryEnabled", false], ["telemetry.crashReportingEnabled", false],
      ["updates.enabled", false], ["ui.open-dialog-startup", false], ["hideSignInPrompt", true]]);
    const listeners = new Map();
    const appConfiguration = {
      get: (k) => config.get(k),
      async set(k, v) { config.set(k, v); (listeners.get(k) ?? []).forEach((cb) => cb(v)); },
      addChangeListener(k, cb) { listeners.set(k, [...(listeners.get(k) ?? []), cb]); },
      removeChangeListener(k, cb) { listeners.set(k, (listeners.get(k) ?? []).filter((c) => c !== cb)); },
    };
    const dataSources = [new S.McapLocalDataSourceFactory(), new S.RemoteDataSourceFactory()];
    window.__layoutStorage = layoutStorage;
    S.ReactDOM.render(
      S.React.createElement(S.App, {
        deepLinks: [window.location.href], appConfiguration, dataSources, layoutStorage,
        extensionLoaders: [], enableGlobalCss: true,
      }),
      document.getElementById("root"),
    );
    window.__boot.stage = "rendered";
  } catch (err) {
    window.__boot = { stage: "error", error: String(err && err.stack || err) };
  }
})();
