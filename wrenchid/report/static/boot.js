// Runs first, in <head>: marks the page as scripted, so the style sheet shows the interactive
// figures instead of their static SVG from the first paint on (report.js undoes it on failure).
document.documentElement.classList.add('js');
