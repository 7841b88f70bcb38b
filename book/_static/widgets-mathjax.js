// The lessons' widgets are drawn in the book's pages by @jupyter-widgets/html-manager, whose views
// typeset their labels with MathJax 2's `MathJax.Hub.Queue(["Typeset", MathJax.Hub, element])`;
// the book serves MathJax 3, which has no `Hub`, so each label threw instead. This gives MathJax 3
// that one call: each element is typeset in turn, once MathJax has started. It is loaded before the
// widgets' bundle, on the pages that show widgets (book/_config.yml: nb_ipywidgets_js).
window.addEventListener("DOMContentLoaded", () => {
  const mathjax = window.MathJax;
  if (mathjax === undefined || mathjax.Hub !== undefined || mathjax.startup === undefined) {
    return; // no MathJax, MathJax 2 itself, or not MathJax 3
  }
  mathjax.Hub = {
    Queue(...commands) {
      for (const command of commands) {
        if (Array.isArray(command) && command[0] === "Typeset" && command[2] instanceof Element) {
          const element = command[2];
          mathjax.startup.promise = mathjax.startup.promise
            .then(() => mathjax.typesetPromise([element]))
            .catch((error) => console.warn("widgets-mathjax: typesetting a widget failed", error));
        }
      }
    },
  };
});
