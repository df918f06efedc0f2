// @ts-check
// Folder uploads lose their sub-folders on the server (Django keeps base names), so the
// relative path of every file travels in a hidden field, in the same order as the files.
const form = document.getElementById("upload-form");
if (form) {
  form.addEventListener("submit", () => {
    /** @type {HTMLInputElement | null} */
    const input = form.querySelector('input[type="file"][name="files"]');
    /** @type {HTMLInputElement | null} */
    const paths = form.querySelector('input[name="paths"]');
    if (input && paths && input.files.length > 0) {
      paths.value = JSON.stringify(Array.from(input.files, (f) => f.webkitRelativePath || f.name));
    }
  });
}
