a: &a [x, x]
b: &b [*a, *a]
c: &c [*b, *b]
d: &d [*c, *c]
e: &e [*d, *d]
f: &f [*e, *e]
g: &g [*f, *f]
h: &h [*g, *g]
i: &i [*h, *h]
j: &j [*i, *i]
k: &k [*j, *j]
l: &l [*k, *k]
m: &m [*l, *l]
n: &n [*m, *m]
o: &o [*n, *n]
p: &p [*o, *o]
q: &q [*p, *p]
r: &r [*q, *q]
s: &s [*r, *r]
t: &t [*s, *s]
u: &u [*t, *t]
v: &v [*u, *u]
w: &w [*v, *v]
x: &x [*w, *w]
y: &y [*x, *x]
z: &z [*y, *y]
name: corpus
fs: 10000
stages:
  model:
    kind: fsm-model
    source: paper-fsm
  pi:
    kind: synth-pi
    model: model
    options: {method: given, kp: 0.0052, ki: 23.0}
  header:
    kind: export
    artefact: pi
  sim:
    kind: simulate
    model: model
    controller: pi
  report:
    kind: report
    simulations: [sim]
