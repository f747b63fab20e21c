// Render the math that pymdownx.arithmatex (generic mode) wraps in `.arithmatex` elements:
// `\(...\)` inline, `\[...\]` display. Only those elements are touched, so a `$` in code or
// in a table is left alone. Material's `document$` fires on every page load, including
// instant navigation; without it (another theme) the page's own load event does.
(function () {
  function renderMath(root) {
    root.querySelectorAll(".arithmatex").forEach(function (element) {
      renderMathInElement(element, {
        delimiters: [
          { left: "\\(", right: "\\)", display: false },
          { left: "\\[", right: "\\]", display: true },
        ],
        throwOnError: false,
      });
    });
  }
  if (typeof document$ !== "undefined") {
    document$.subscribe(function (page) {
      renderMath(page.body);
    });
  } else {
    document.addEventListener("DOMContentLoaded", function () {
      renderMath(document.body);
    });
  }
})();
