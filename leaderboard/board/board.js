function sortTable(th) {
  const table = th.closest('table'), body = table.tBodies[0];
  const index = Array.from(th.parentNode.children).indexOf(th);
  const ascending = th.dataset.order !== 'asc';
  table.querySelectorAll('th').forEach(h => { delete h.dataset.order; });
  th.dataset.order = ascending ? 'asc' : 'desc';
  const key = row => {
    const cell = row.children[index];
    const raw = cell.dataset.value !== undefined ? cell.dataset.value : cell.textContent;
    const number = parseFloat(raw);
    return raw === '' ? null : (isNaN(number) ? raw : number);
  };
  Array.from(body.rows).filter(row => !row.classList.contains('ceiling'))
    .sort((a, b) => {
      const x = key(a), y = key(b);
      if (x === null || y === null) return (x === null) - (y === null);  // blanks last
      if (typeof x !== typeof y) return typeof x === 'number' ? -1 : 1;
      return (x > y ? 1 : x < y ? -1 : 0) * (ascending ? 1 : -1);
    })
    .forEach(row => body.appendChild(row));
}
