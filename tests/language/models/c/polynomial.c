/* C functions of ExternalC.mdl (the language tests): a polynomial by Horner's rule, a scaled
   value, and the least and largest element of a vector, written through pointers. */
#include <stddef.h>

double polyEval(const double *c, int n, double x)
{
  double y = 0.0;
  for (int i = 0; i < n; i++)
    y = y*x + c[i];
  return y;
}

double scaled(double x, int k)
{
  return k*x;
}

void minmax(const double *v, size_t n, double *lo, double *hi)
{
  *lo = v[0];
  *hi = v[0];
  for (size_t i = 1; i < n; i++) {
    if (v[i] < *lo) *lo = v[i];
    if (v[i] > *hi) *hi = v[i];
  }
}
