/* Copied unchanged (below this comment) from the project's shared speed baselines (shared/bench/batch_metrics.c),
 * so that benchmarks/bench_vs_c.py builds it from a clean checkout. */
/* Physical-limit baseline for metrics-only batches: N case-study runs (sg law, RK4, 1 ms, 10 s), random theta
 * (+-50 %) and x0 (uniform [-1,1]^2), each computing on the fly what a sweep row holds: IAE/ISE and max|e| after
 * 5 s of e1 and e2, settling index of e1, theta_tilde final and convergence indices, control effort, V's largest
 * rise. No trajectory is stored. Parameters come from a per-run array (as a generic kernel must), not constants.
 * Usage: batch_metrics N  -> prints seconds per run (single thread). */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
static inline double sgn(double v){return (v>0)-(v<0);}
typedef struct {double k0,k1,p00,p01,p11,th0,th1,th2,g;} Par;
static inline void f(double t,const double*s,const Par*p,double*d,double*o){
  double c=cos(t), sn=sin(t);
  double e1=s[0]-c, e2=s[1]+sn, sv=e1*p->p01+e2*p->p11;
  double p0=sgn(s[1]),p1=s[0],p2=s[1];
  double h0=-sv*p0-p->g*s[2],h1=-sv*p1-p->g*s[3],h2=-sv*p2-p->g*s[4];
  double u=-c-p->k0*e1-p->k1*e2+h0*p0+h1*p1+h2*p2;
  d[0]=s[1]; d[1]=u-(p->th0*p0+p->th1*p1+p->th2*p2); d[2]=sv*p0; d[3]=sv*p1; d[4]=sv*p2;
  if(o){ double a0=h0-p->th0+sv*p0, a1=h1-p->th1+sv*p1, a2=h2-p->th2+sv*p2; /* theta_tilde + psi */
    o[0]=e1;o[1]=e2;o[2]=u;o[3]=h0;o[4]=h1;o[5]=h2;
    o[6]=0.5*(p->p00*e1*e1+2*p->p01*e1*e2+p->p11*e2*e2)+0.5*(a0*a0+a1*a1+a2*a2)/p->g;}
}
static void run(const Par*p,double x10,double x20,double*m){
  double h=1e-3,s[5]={x10,x20,0,0,0},k1[5],k2[5],k3[5],k4[5],tmp[5],o[7],eprev[2],uprev,vmin;
  f(0,s,p,k1,o); eprev[0]=o[0];eprev[1]=o[1];uprev=o[2];vmin=o[6];
  for(int j=0;j<12;j++)m[j]=0;
  for(int i=0;i<10000;i++){double t=i*h,tn=(i+1)*h;
    for(int j=0;j<5;j++)tmp[j]=s[j]+h/2*k1[j]; f(t+h/2,tmp,p,k2,0);
    for(int j=0;j<5;j++)tmp[j]=s[j]+h/2*k2[j]; f(t+h/2,tmp,p,k3,0);
    for(int j=0;j<5;j++)tmp[j]=s[j]+h*k3[j];   f(tn,tmp,p,k4,0);
    for(int j=0;j<5;j++)s[j]+=h/6*(k1[j]+2*k2[j]+2*k3[j]+k4[j]);
    f(tn,s,p,k1,o);
    for(int q=0;q<2;q++){double a=o[q],b=eprev[q]; m[3*q]+=0.5*h*(fabs(a)+fabs(b)); m[3*q+1]+=0.5*h*(a*a+b*b);
      if(tn>=5.0&&fabs(a)>m[3*q+2])m[3*q+2]=fabs(a); eprev[q]=a;}
    if(!(fabs(o[0])<0.01))m[6]=i+1;
    double th[3]={p->th0,p->th1,p->th2};
    for(int q=0;q<3;q++) if(!(fabs(o[3+q]-th[q])<0.01)) m[7]=i+1;
    m[8]+=0.5*h*(o[2]*o[2]+uprev*uprev); uprev=o[2];
    if(o[6]<vmin)vmin=o[6]; if(o[6]-vmin>m[9])m[9]=o[6]-vmin;
    if(!(fabs(s[0])<1e6&&fabs(s[1])<1e6)){m[10]=1;break;}
  }
  m[11]=o[3]-p->th0;
}
int main(int argc,char**argv){
  int N=argc>1?atoi(argv[1]):2000; srand(1); double acc=0,m[12]; struct timespec a,b;
  clock_gettime(CLOCK_MONOTONIC,&a);
  for(int r=0;r<N;r++){ double u[5]; for(int j=0;j<5;j++)u[j]=rand()/(double)RAND_MAX;
    Par p={10,5,1.35,0.05,0.11,0.3*(0.5+u[0]),0.1*(0.5+u[1]),0.3*(0.5+u[2]),120};
    run(&p,2*u[3]-1,2*u[4]-1,m); acc+=m[0]+m[11];}
  clock_gettime(CLOCK_MONOTONIC,&b);
  double dt=(b.tv_sec-a.tv_sec)+(b.tv_nsec-a.tv_nsec)*1e-9;
  printf("C metrics-only: %.4f ms per run, %.0f runs/s per core (checksum %.6f)\n",dt/N*1e3,N/dt,acc/N);}
