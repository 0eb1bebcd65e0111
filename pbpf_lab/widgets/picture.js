// A widget's picture (pbpf_lab.widgets.picture.Picture): the JPEG the kernel drew, shown as
// an <img>, and where it was clicked, sent back as fractions of its width and height so the
// kernel can turn a click into the figure's coordinates whatever size the page shows it at.

function render({model, el}) {
  const img = document.createElement("img");
  img.className = "pbpf-picture";
  img.style.cssText = "max-width: 100%; height: auto; display: block";
  let url = null;

  function show() {
    const data = model.get("value");
    if (!data || data.byteLength === 0) return;
    const blob = new Blob([data], {type: "image/" + model.get("format")});
    const next = URL.createObjectURL(blob);
    img.src = next;
    if (url) URL.revokeObjectURL(url);
    url = next;
  }

  function cursor() {
    img.style.cursor = model.get("clickable") ? "crosshair" : "default";
  }

  img.addEventListener("click", (event) => {
    if (!model.get("clickable")) return;
    const box = img.getBoundingClientRect();
    if (box.width <= 0 || box.height <= 0) return;
    model.send({
      type: "click",
      x: (event.clientX - box.left) / box.width,
      y: (event.clientY - box.top) / box.height,
    });
  });

  show();
  cursor();
  model.on("change:value", show);
  model.on("change:clickable", cursor);
  el.appendChild(img);
  return () => {
    model.off("change:value", show);
    model.off("change:clickable", cursor);
    if (url) URL.revokeObjectURL(url);
  };
}

export default {render};
