/* A vector table as an external object (Modelica 12.9.7), after Modelica by Example's
   VectorTable: the constructor copies the rows (x, y) of a matrix, interpolateVectorTable
   interpolates linearly between them (held at the ends), the destructor frees it. The counters
   let a test see that every object made is destroyed. */
#include <stdlib.h>

typedef struct {
  double *x;
  double *y;
  size_t n;
  size_t last;
} VectorTable;

static int made = 0;
static int alive = 0;

void *createVectorTable(const double *data, size_t rows) {
  VectorTable *table = (VectorTable *) malloc(sizeof(VectorTable));
  size_t i;
  if (table == NULL) return NULL;
  table->x = (double *) malloc(rows * sizeof(double));
  table->y = (double *) malloc(rows * sizeof(double));
  for (i = 0; i < rows; i++) {
    table->x[i] = data[2 * i];
    table->y[i] = data[2 * i + 1];
  }
  table->n = rows;
  table->last = 0;
  made++;
  alive++;
  return (void *) table;
}

void destroyVectorTable(void *object) {
  VectorTable *table = (VectorTable *) object;
  if (table == NULL) return;
  free(table->x);
  free(table->y);
  free(table);
  alive--;
}

double interpolateVectorTable(void *object, double u) {
  VectorTable *table = (VectorTable *) object;
  size_t i = table->last;
  double p;
  if (u <= table->x[0]) return table->y[0];
  if (u >= table->x[table->n - 1]) return table->y[table->n - 1];
  while (i > 0 && u < table->x[i]) i--;
  while (i + 1 < table->n - 1 && u >= table->x[i + 1]) i++;
  table->last = i;
  p = (u - table->x[i]) / (table->x[i + 1] - table->x[i]);
  return (1 - p) * table->y[i] + p * table->y[i + 1];
}

int vectorTablesMade(void) { return made; }
int vectorTablesAlive(void) { return alive; }
