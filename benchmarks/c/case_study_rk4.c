/* Copied unchanged (below this comment) from the project's shared speed baselines (shared/bench/case_study_rk4.c),
 * so that benchmarks/bench_vs_c.py builds it from a clean checkout. */
/* Speed baseline: the case study (sg law), fixed-step RK4, h = 1 ms, 10 s, in plain C. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
static const double K0=10,K1=5,P0=0.05,P1=0.11,T0=0.3,T1=0.1,T2=0.3,G=120;
static inline double sgn(double v){return (v>0)-(v<0);}
static void f(double t,const double*s,double*d){
  double e1=s[0]-cos(t), e2=s[1]+sin(t), sv=e1*P0+e2*P1;
  double p0=sgn(s[1]),p1=s[0],p2=s[1];
  double h0=-sv*p0-G*s[2],h1=-sv*p1-G*s[3],h2=-sv*p2-G*s[4];
  double u=-cos(t)-K0*e1-K1*e2+h0*p0+h1*p1+h2*p2;
  d[0]=s[1]; d[1]=u-(T0*p0+T1*p1+T2*p2); d[2]=sv*p0; d[3]=sv*p1; d[4]=sv*p2;}
/* argv[2] = "rec": also store what a simulation returns at every step (t, x, e, u, theta_hat, V: 11 doubles). */
int main(int argc,char**argv){
  int reps=argc>1?atoi(argv[1]):100, rec=argc>2; double h=1e-3,acc=0; struct timespec a,b;
  double *R=rec?malloc(sizeof(double)*11*10001):0;
  clock_gettime(CLOCK_MONOTONIC,&a);
  for(int r=0;r<reps;r++){
    double s[5]={0.5,0,0,0,0},k1[5],k2[5],k3[5],k4[5],tmp[5];
    for(int i=0;i<10000;i++){double t=i*h;
      f(t,s,k1); for(int j=0;j<5;j++)tmp[j]=s[j]+h/2*k1[j];
      f(t+h/2,tmp,k2); for(int j=0;j<5;j++)tmp[j]=s[j]+h/2*k2[j];
      f(t+h/2,tmp,k3); for(int j=0;j<5;j++)tmp[j]=s[j]+h*k3[j];
      f(t+h,tmp,k4); for(int j=0;j<5;j++)s[j]+=h/6*(k1[j]+2*k2[j]+2*k3[j]+k4[j]);
      if(rec){double tn=t+h,e1=s[0]-cos(tn),e2=s[1]+sin(tn),sv=e1*P0+e2*P1,p0=sgn(s[1]),*o=R+11*(i+1);
        double h0=-sv*p0-G*s[2],h1=-sv*s[0]-G*s[3],h2=-sv*s[1]-G*s[4];
        o[0]=tn;o[1]=s[0];o[2]=s[1];o[3]=e1;o[4]=e2;o[5]=-cos(tn)-K0*e1-K1*e2+h0*p0+h1*s[0]+h2*s[1];
        o[6]=h0;o[7]=h1;o[8]=h2;o[9]=0.5*(1.35*e1*e1+2*P0*e1*e2+P1*e2*e2);o[10]=sv;}}
    if(rec)acc+=R[11*10000+6]*0;
    acc+=s[0];}
  clock_gettime(CLOCK_MONOTONIC,&b);
  double dt=(b.tv_sec-a.tv_sec)+(b.tv_nsec-a.tv_nsec)*1e-9;
  printf(rec?"C rk4 recording: %.3f ms per 10 s trajectory (x1(10)=%.5f)\n":"C rk4: %.3f ms per 10 s trajectory (x1(10)=%.5f)\n",dt/reps*1e3,acc/reps);}
