// ratmotion viewer: boot loader (a classic script, run first).
//
// The page embeds three.js and the viewer as gzip-compressed, base64-encoded module sources in
// <script type="text/plain" id="mod-NAME"> elements.  This script records errors, inflates the
// modules (DecompressionStream), points each module's imports at the blob URLs of the modules
// it imports, and imports the viewer: no network, no server.
(function () {
  "use strict";
  var state = {ready: false, errors: [], objects: {}};
  window.ratmotionViewer = state;
  function record(message) {
    state.errors.push(String(message));
    var status = document.getElementById("status");
    if (status) {
      status.textContent = "error: " + message;
      status.className = "error";
    }
  }
  state.record = record;
  window.addEventListener("error", function (e) {
    record(e.message || (e.error && e.error.message) || "script error");
  });
  window.addEventListener("unhandledrejection", function (e) {
    record((e.reason && (e.reason.stack || e.reason.message)) || e.reason);
  });
  var consoleError = console.error;
  console.error = function () {
    record(Array.prototype.join.call(arguments, " "));
    consoleError.apply(console, arguments);
  };

  function source(id) {
    var el = document.getElementById(id);
    if (!el) {
      throw new Error("missing module " + id);
    }
    var bin = atob(el.textContent.replace(/\s+/g, ""));
    var bytes = new Uint8Array(bin.length);
    for (var i = 0; i < bin.length; i++) {
      bytes[i] = bin.charCodeAt(i);
    }
    var stream = new Blob([bytes]).stream().pipeThrough(new DecompressionStream("gzip"));
    return new Response(stream).text();
  }
  // import specifiers (static imports and re-exports: from '...', import '...') -> blob URLs
  function link(text, map) {
    return text.replace(/(\bfrom\s*|\bimport\s*)(['"])([^'"\n]+)\2/g, function (m, kw, q, spec) {
      return Object.prototype.hasOwnProperty.call(map, spec) ? kw + q + map[spec] + q : m;
    });
  }
  function blob(text) {
    return URL.createObjectURL(new Blob([text], {type: "text/javascript"}));
  }
  async function boot() {
    if (typeof DecompressionStream === "undefined") {
      throw new Error("this browser has no DecompressionStream (needed to unpack three.js)");
    }
    var texts = await Promise.all(["mod-three-core", "mod-three", "mod-buffer-geometry-utils",
      "mod-skeleton-utils", "mod-gltf-loader", "mod-orbit-controls"].map(source));
    var core = blob(texts[0]);
    var three = blob(link(texts[1], {"./three.core.js": core}));
    var bgu = blob(link(texts[2], {"three": three}));
    var sku = blob(link(texts[3], {"three": three}));
    var gltf = blob(link(texts[4], {"three": three, "../utils/BufferGeometryUtils.js": bgu,
      "../utils/SkeletonUtils.js": sku}));
    var orbit = blob(link(texts[5], {"three": three}));
    var app = document.getElementById("ratmotion-app").textContent;
    var main = blob(link(app, {"three": three, "three/addons/controls/OrbitControls.js": orbit,
      "three/addons/loaders/GLTFLoader.js": gltf}));
    await import(main);
  }
  boot().catch(function (e) {
    record((e && (e.stack || e.message)) || e);
  });
})();
