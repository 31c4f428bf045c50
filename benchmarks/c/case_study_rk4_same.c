/* The recording loop of benchmarks/c/case_study_rk4.c (a copy of shared/bench/case_study_rk4.c), recording at
 * every step exactly what adaptcomp.simulate records for the case study: t; the state y = [x1, x2, z1, z2, z3];
 * the 13 signals [xd1, xd2, e1, e2, s, phi1..3, theta_hat1..3, u, V] with the whole V,
 * (1/2) e^T P e + (1/2) (theta_tilde + psi)^T Gamma^-1 (theta_tilde + psi); 19 doubles a step where the
 * shared loop stores 11. Integration and arithmetic are the shared loop's, unchanged.
 *   ./a.out 300 rec   prints "C rk4 recording (same as simulate): X ms per 10 s trajectory" */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
static const double K0=10,K1=5,P0=0.05,P1=0.11,T0=0.3,T1=0.1,T2=0.3,G=120;
static const double PP00=1.35,PP01=0.05,PP11=0.11; /* P of the case study (docs/math.md) */
static inline double sgn(double v){return (v>0)-(v<0);}
static void f(double t,const double*s,double*d){
  double e1=s[0]-cos(t), e2=s[1]+sin(t), sv=e1*P0+e2*P1;
  double p0=sgn(s[1]),p1=s[0],p2=s[1];
  double h0=-sv*p0-G*s[2],h1=-sv*p1-G*s[3],h2=-sv*p2-G*s[4];
  double u=-cos(t)-K0*e1-K1*e2+h0*p0+h1*p1+h2*p2;
  d[0]=s[1]; d[1]=u-(T0*p0+T1*p1+T2*p2); d[2]=sv*p0; d[3]=sv*p1; d[4]=sv*p2;}
int main(int argc,char**argv){
  int reps=argc>1?atoi(argv[1]):100; double h=1e-3,acc=0; struct timespec a,b;
  double *T=malloc(sizeof(double)*10001),*Y=malloc(sizeof(double)*5*10001),*O=malloc(sizeof(double)*13*10001);
  clock_gettime(CLOCK_MONOTONIC,&a);
  for(int r=0;r<reps;r++){
    double s[5]={0.5,0,0,0,0},k1[5],k2[5],k3[5],k4[5],tmp[5];
    for(int i=0;i<10000;i++){double t=i*h;
      f(t,s,k1); for(int j=0;j<5;j++)tmp[j]=s[j]+h/2*k1[j];
      f(t+h/2,tmp,k2); for(int j=0;j<5;j++)tmp[j]=s[j]+h/2*k2[j];
      f(t+h/2,tmp,k3); for(int j=0;j<5;j++)tmp[j]=s[j]+h*k3[j];
      f(t+h,tmp,k4); for(int j=0;j<5;j++)s[j]+=h/6*(k1[j]+2*k2[j]+2*k3[j]+k4[j]);
      double tn=t+h,xd1=cos(tn),xd2=-sin(tn),e1=s[0]-xd1,e2=s[1]-xd2,sv=e1*P0+e2*P1,p0=sgn(s[1]);
      double h0=-sv*p0-G*s[2],h1=-sv*s[0]-G*s[3],h2=-sv*s[1]-G*s[4];
      double w0=-G*s[2]-T0,w1=-G*s[3]-T1,w2=-G*s[4]-T2; /* theta_tilde + psi = theta_hat0 - Gamma z - theta */
      double *y=Y+5*(i+1),*o=O+13*(i+1);
      T[i+1]=tn; for(int j=0;j<5;j++)y[j]=s[j];
      o[0]=xd1;o[1]=xd2;o[2]=e1;o[3]=e2;o[4]=sv;o[5]=p0;o[6]=s[0];o[7]=s[1];o[8]=h0;o[9]=h1;o[10]=h2;
      o[11]=-cos(tn)-K0*e1-K1*e2+h0*p0+h1*s[0]+h2*s[1];
      o[12]=0.5*(PP00*e1*e1+2*PP01*e1*e2+PP11*e2*e2)+0.5/G*(w0*w0+w1*w1+w2*w2);}
    acc+=s[0]+O[13*10000+12]*0;}
  clock_gettime(CLOCK_MONOTONIC,&b);
  double dt=(b.tv_sec-a.tv_sec)+(b.tv_nsec-a.tv_nsec)*1e-9;
  printf("C rk4 recording (same as simulate): %.3f ms per 10 s trajectory (x1(10)=%.5f)\n",dt/reps*1e3,acc/reps);}
