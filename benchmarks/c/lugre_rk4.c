/* Speed baseline of issue 11: a LuGre servo with a spring, compensated by the sg law with the
 * Coulomb-viscous-spring basis, 30 s at h = 1 us (3e7 RK4 steps), in plain C, written the obvious way.
 *   ./a.out continuous   the law inside the RK4 stages (adaptcomp's continuous mode)
 *   ./a.out sampled      Ts = 1 ms, 1000 RK4 substeps of the plant with u held, the law by forward Euler
 * Both print the seconds of one run and x1(30), theta_hat(30) (to compare with adaptcomp). */
#include <math.h>
#include <stdio.h>
#include <string.h>
#include <time.h>
static const double K0=10,K1=5,P0=0.05,P1=0.11,G=120,GP=1;
static const double S0=1e5,S1=316.2,S2=0.3,FC=0.3,FS=0.45,VS=0.01,KS=0.1;
static inline double sgn(double v){return (v>0)-(v<0);}
static inline double fric(double v,double w,double*dw){
  double g=FC+(FS-FC)*exp(-(v/VS)*(v/VS)); *dw=v-S0*fabs(v)*w/g; return S0*w+S1*(*dw)+S2*v;}
/* continuous: s = [x1, x2, c1, c2, c3, w]; theta_hat = c - GP phi sv, c' = -G phi sv */
static void fc(double t,const double*s,double*d){
  double e1=s[0]-cos(t),e2=s[1]+sin(t),sv=e1*P0+e2*P1,p0=sgn(s[1]),p1=s[0],p2=s[1],dw;
  double h0=s[2]-GP*p0*sv,h1=s[3]-GP*p1*sv,h2=s[4]-GP*p2*sv;
  double u=-cos(t)-K0*e1-K1*e2+h0*p0+h1*p1+h2*p2, F=fric(s[1],s[5],&dw);
  d[0]=s[1]; d[1]=u-F-KS*s[0]; d[2]=-G*p0*sv; d[3]=-G*p1*sv; d[4]=-G*p2*sv; d[5]=dw;}
static void fp(const double*s,double u,double*d){double dw,F=fric(s[1],s[2],&dw);d[0]=s[1];d[1]=u-F-KS*s[0];d[2]=dw;}
int main(int argc,char**argv){
  int sampled=argc>1&&!strcmp(argv[1],"sampled"); struct timespec a,b; double th[3];
  clock_gettime(CLOCK_MONOTONIC,&a);
  if(!sampled){double h=1e-6,s[6]={0.5,0,0,0,0,0},k1[6],k2[6],k3[6],k4[6],tmp[6];
    for(long i=0;i<30000000L;i++){double t=i*h;
      fc(t,s,k1); for(int j=0;j<6;j++)tmp[j]=s[j]+h/2*k1[j];
      fc(t+h/2,tmp,k2); for(int j=0;j<6;j++)tmp[j]=s[j]+h/2*k2[j];
      fc(t+h/2,tmp,k3); for(int j=0;j<6;j++)tmp[j]=s[j]+h*k3[j];
      fc(t+h,tmp,k4); for(int j=0;j<6;j++)s[j]+=h/6*(k1[j]+2*k2[j]+2*k3[j]+k4[j]);}
    double t=30,e1=s[0]-cos(t),e2=s[1]+sin(t),sv=e1*P0+e2*P1;
    th[0]=s[2]-GP*sgn(s[1])*sv; th[1]=s[3]-GP*s[0]*sv; th[2]=s[4]-GP*s[1]*sv;
    clock_gettime(CLOCK_MONOTONIC,&b);
    printf("C continuous: %.3f s (x1(30) = %.9f, theta_hat = %.6f %.6f %.6f)\n",(b.tv_sec-a.tv_sec)+(b.tv_nsec-a.tv_nsec)*1e-9,s[0],th[0],th[1],th[2]);
  } else {double ts=1e-3,h=ts/1000,x[3]={0.5,0,0},c[3]={0,0,0},k1[3],k2[3],k3[3],k4[3],tmp[3];
    for(long k=0;k<=30000;k++){double t=k*ts,e1=x[0]-cos(t),e2=x[1]+sin(t),sv=e1*P0+e2*P1,p[3]={sgn(x[1]),x[0],x[1]};
      for(int j=0;j<3;j++)th[j]=c[j]-GP*p[j]*sv;
      double u=-cos(t)-K0*e1-K1*e2+th[0]*p[0]+th[1]*p[1]+th[2]*p[2];
      if(k==30000)break;
      for(int j=0;j<3;j++)c[j]+=ts*(-G*p[j]*sv);
      for(int i=0;i<1000;i++){
        fp(x,u,k1); for(int j=0;j<3;j++)tmp[j]=x[j]+h/2*k1[j];
        fp(tmp,u,k2); for(int j=0;j<3;j++)tmp[j]=x[j]+h/2*k2[j];
        fp(tmp,u,k3); for(int j=0;j<3;j++)tmp[j]=x[j]+h*k3[j];
        fp(tmp,u,k4); for(int j=0;j<3;j++)x[j]+=h/6*(k1[j]+2*k2[j]+2*k3[j]+k4[j]);}}
    clock_gettime(CLOCK_MONOTONIC,&b);
    printf("C sampled: %.3f s (x1(30) = %.9f, theta_hat = %.6f %.6f %.6f)\n",(b.tv_sec-a.tv_sec)+(b.tv_nsec-a.tv_nsec)*1e-9,x[0],th[0],th[1],th[2]);}
}
