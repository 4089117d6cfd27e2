// Printing: open every collapsed <details> first, so the paper shows what they hold.
addEventListener('beforeprint', function () {
  document.querySelectorAll('details').forEach(function (d) { d.open = true; });
});
